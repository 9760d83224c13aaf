"""meshseq.core.axes: the one up-axis vocabulary (issue #10), checked against hand-written rotations."""

import numpy as np
import pytest

import meshseq

from meshseq.core.axes import UP_AXES, known_up, parse_up, up_value, rotation_between, to_y_up, up_basis, up_vector
from meshseq.core.errors import UsageError
from meshseq.core.sequence import MeshSequence

_UNIT = {"+X": [1, 0, 0], "-X": [-1, 0, 0], "+Y": [0, 1, 0], "-Y": [0, -1, 0], "+Z": [0, 0, 1], "-Z": [0, 0, -1]}


@pytest.mark.parametrize("text,expected", [("+Y", "+Y"), ("-z", "-Z"), ("Y", "+Y"), ("y", "+Y"), (" +x ", "+X"), ("-X", "-X")])
def test_parse_up_spellings(text, expected):
    assert parse_up(text) == expected


@pytest.mark.parametrize("bad", ["up", "+W", "", "++Y", None, 1, "YZ"])
def test_parse_up_refuses_with_the_argument_named(bad):
    with pytest.raises(UsageError, match=r"^solver\.up: expected one of \+X -X \+Y -Y \+Z -Z"):
        parse_up(bad, where="solver.up")
    assert known_up(bad) is None
    with pytest.raises(ValueError, match="expected one of"):
        up_value(bad)


@pytest.mark.parametrize("a", UP_AXES)
@pytest.mark.parametrize("b", UP_AXES)
def test_rotation_between_is_proper_and_maps_up_to_up(a, b):
    R = rotation_between(a, b)
    assert np.array_equal(R @ R.T, np.eye(3))  # integer entries: exact
    assert round(np.linalg.det(R)) == 1
    assert np.array_equal(R @ np.array(_UNIT[a], float), np.array(_UNIT[b], float))


def test_z_up_to_y_up_is_blenders_export():
    # Blender's Y-up exporters write (x, y, z) -> (x, z, -y)
    p = np.array([1.0, 2.0, 3.0])
    assert np.array_equal(to_y_up("+Z") @ p, [1.0, 3.0, -2.0])
    assert np.array_equal(rotation_between("+Z", "+Y"), to_y_up("z"))


def test_up_vector_and_basis():
    assert np.array_equal(up_vector("-y"), [0, -1, 0])
    u, e1, e2 = up_basis("+Y")
    assert np.array_equal(e1, [1, 0, 0]) and np.array_equal(e2, [0, 0, 1])
    u, e1, e2 = up_basis("+Z")
    assert np.array_equal(np.cross(e1, e2), u)


def test_sequence_uses_the_vocabulary():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert MeshSequence(V, [[0, 1, 2]], up="-z").up == "-Z"
    with pytest.raises(UsageError, match=r"^up: expected one of"):
        MeshSequence(V, [[0, 1, 2]], up="sideways")


def test_npz_reader_takes_any_spelling(tmp_path):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    p = tmp_path / "a.npz"
    np.savez(p, vertices=V[None], faces=np.array([[0, 1, 2]]), up=np.array("z"))
    assert meshseq.load(p).up == "+Z"
    np.savez(p, vertices=V[None], faces=np.array([[0, 1, 2]]), up=np.array("sideways"))
    with pytest.raises(meshseq.FormatError, match="key 'up'"):
        meshseq.load(p)
