"""``deform_mesh``: one mesh, one keyframe (what ``meshseq deform`` runs), at the library level."""

import numpy as np
import pytest

from meshseq.datasets import twist_bar
from meshseq.errors import SpecError, UsageError
from meshseq.spec import deform_mesh


def _spec(translate):
    return {
        "version": 1,
        "solver": {"weights": "cotan", "iterations": 8, "keyframe_init": "linear"},
        "handles": {"bottom": {"group": "bottom"}, "top": {"group": "top"}},
        "keyframes": [{"frame": 0, "handles": {"top": {"translate": translate}}}],
    }


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=1, cross_divisions=4, length_divisions=11)


def test_zero_translation_gives_the_mesh_back(bar):
    out, rep = deform_mesh(bar, _spec([0.0, 0.0, 0.0]))
    assert np.abs(out.vertices - bar.vertices).max() <= 1e-9 * bar.diagonal
    assert rep["constraint_error"]["max"] <= 1e-12


def test_handle_reaches_its_target_and_the_other_stays(bar):
    V = bar.vertices[0]
    top, bottom = bar.groups["top"], bar.groups["bottom"]
    d = np.array([0.3, 0.0, 0.1]) * bar.diagonal
    out, rep = deform_mesh(bar, _spec(list(d)))
    U = out.vertices[0]
    assert np.linalg.norm(U[top].mean(0) - (V[top].mean(0) + d)) <= 1e-9 * bar.diagonal
    assert np.abs(U[bottom] - V[bottom]).max() <= 1e-12 * bar.diagonal
    # the top cap moves rigidly (anchor mode: rotation solved, shape kept)
    e0 = np.linalg.norm(V[top][:, None] - V[top][None], axis=2)
    e1 = np.linalg.norm(U[top][:, None] - U[top][None], axis=2)
    assert np.abs(e1 - e0).max() <= 1e-9 * bar.diagonal
    assert rep["energies"] == sorted(rep["energies"], reverse=True)


def test_needs_one_mesh_and_one_keyframe_at_frame_0(bar):
    two = twist_bar(frames=2, cross_divisions=4, length_divisions=11)
    with pytest.raises(UsageError, match="one frame"):
        deform_mesh(two, _spec([0, 0, 0]))
    spec = _spec([0, 0, 0])
    spec["keyframes"][0]["frame"] = 3
    with pytest.raises(SpecError, match=r"keyframes\[0\]\.frame"):
        deform_mesh(bar, spec)
