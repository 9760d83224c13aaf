"""Every ``[solver]`` option set in a studio session reaches its propagate, is saved in its spec, and
`meshseq edit` replays that spec to the studio's vertices.

The options are those of the spec model (``SolverSpec``): a new option fails
``test_every_spec_option_is_covered`` until it has a case here.  Each case also checks that the
option changed the result (against the same session with the default options), where it should.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import load, save
from meshseq.cli.app import main as cli_main
from meshseq.core.errors import SpecError
from meshseq.datasets.twist_bar import twist_bar
from meshseq.geometry.control import control_mesh
from meshseq.spec.models import SolverSpec, load_spec
from meshseq.studio.session import EditSession

#: the studio re-solves nothing itself, so a replay agrees to round-off
REPLAY_ATOL = 1e-9

#: (option, a value other than the default, whether the result must differ from the default's)
CASES = [
    ("weights", "cotan", True),
    ("keyframe_method", "subspace", True),
    ("keyframe_init", "subspace", True),
    ("control_mesh", "CAGE", True),  # a control mesh file (written by the test): the subspace start from it
    ("iterations", 2, True),
    ("refine_iterations", 1, True),
    ("refine_target", 0.0, None),  # off: the result differs only where refinement had acted
    ("outside", "linear", True),
    ("propagation", "displacement", True),
    ("handle_paths", "curve", True),
    ("volume", "offset", True),
    ("chunk_frames", 3, False),  # memory bound only: the same vertices
]


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=8, cross_divisions=4, length_divisions=8).replace(name="bar")


def session_edit(seq, options: dict) -> EditSession:
    """A session started from a spec whose keyframes move the tip and leave the base held (a
    handle the studio pins at every keyframe it makes is "moved", and rotation paths then fall
    back to eq. (5), so ``handle_paths`` would change nothing); ``options`` are set in the session,
    then both keyframes are dragged as the gizmo drags them."""
    y = seq.vertices[0, :, 1]
    s = EditSession(seq, spec={
        "version": 1, "handles": {"base": {"vertices": [int(np.argmin(y))]}, "tip": {"vertices": [int(np.argmax(y))]}},
        "keyframes": [{"frame": 3, "handles": {"tip": {"translate": [0, 0, 0]}}},
                      {"frame": 6, "handles": {"tip": {"translate": [0, 0, 0]}}}]})
    for key, value in options.items():
        s.set_option(key, value)
    s.drag("tip", 3, [0.3, 0.1, 0.0], final=True)
    R = np.array([[np.cos(0.7), 0, np.sin(0.7)], [0, 1, 0], [-np.sin(0.7), 0, np.cos(0.7)]])
    s.drag("tip", 6, [0.0, 0.2, 0.1], rotation=R, final=True)
    return s


def test_every_spec_option_is_covered():
    assert [k for k, _, _ in CASES] == list(SolverSpec.model_fields)


@pytest.mark.slow  # two propagations and a replay per option: about 3 s each, 35 s in all
@pytest.mark.parametrize("key, value, differs", CASES, ids=[f"{k}={v}" for k, v, _ in CASES])
def test_option_set_in_the_studio_replays_with_meshseq_edit(bar, tmp_path, key, value, differs, capfd):
    if key == "control_mesh":
        Vc, Fc = control_mesh(bar.vertices[0], bar.faces, target_faces=200)
        cage = tmp_path / "cage.obj"
        save(type(bar)(Vc[None], Fc), cage)
        value = str(cage)
    s = session_edit(bar, {key: value})
    assert s.options[key] == value
    ed = s.editor()
    if key != "control_mesh":
        assert getattr(ed, key) == value  # the studio's editor runs with it
    else:
        assert ed.keyframe_init == "subspace"  # a control mesh makes the subspace start the default
    out = s.propagate().vertices
    seq_path, spec_path, res = tmp_path / "bar.npz", tmp_path / "edit.toml", tmp_path / "out.npz"
    save(bar, seq_path)
    s.save_spec(spec_path)
    assert load_spec(spec_path).solver.model_dump()[key] == value  # the spec says so
    assert cli_main(["-q", "edit", str(seq_path), str(spec_path), "-o", str(res)]) == 0, capfd.readouterr().err
    d = np.abs(load(res).vertices - out).max()
    assert d <= REPLAY_ATOL, f"meshseq edit replay differs from the studio's result by {d:.3g}"
    if differs is not None:
        default = session_edit(bar, {}).propagate().vertices
        changed = np.abs(default - out).max()
        assert (changed > 1e-6) == differs, f"{key}={value!r} changed the result by {changed:.3g}"


def test_a_bad_option_is_refused_and_changes_nothing(bar):
    s = EditSession(bar)
    with pytest.raises(SpecError, match=r"solver\.iterations: expected"):
        s.set_option("iterations", -1)
    with pytest.raises(SpecError, match="expected one of weights"):
        s.set_option("wieghts", "cotan")
    assert s.solver == {} and s.options == SolverSpec().model_dump(mode="json")


def test_options_given_to_the_session_override_the_spec(bar):
    spec = {"version": 1, "solver": {"weights": "cotan", "iterations": 3}, "handles": {"a": {"vertices": [0]}}}
    s = EditSession(bar, spec=spec, options={"iterations": 5})
    assert s.to_spec()["solver"] == {"weights": "cotan", "iterations": 5}
