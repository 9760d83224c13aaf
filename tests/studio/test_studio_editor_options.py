"""The studio session holds one EditorOptions record, lowered from its [solver] table by the spec's one
lowering (meshseq.spec.lowering.solver_options): what `meshseq edit` runs is what the session runs."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import save
from meshseq.core.errors import SpecError
from meshseq.datasets.twist_bar import twist_bar
from meshseq.geometry.control import control_mesh
from meshseq.spacetime.options import EditorOptions
from meshseq.spec.lowering import solver_options
from meshseq.spec.models import load_spec, save_spec
from meshseq.studio.session import EditSession


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=6, cross_divisions=4, length_divisions=6).replace(name="bar")


def spec_with(solver: dict) -> dict:
    return {"version": 1, "solver": solver, "handles": {"a": {"vertices": [0]}, "b": {"vertices": [5]}},
            "keyframes": [{"frame": 2, "handles": {"b": {"translate": [0.1, 0, 0]}}}]}


def test_the_session_options_are_the_specs_lowering(bar, tmp_path):
    Vc, Fc = control_mesh(bar.vertices[0], bar.faces, target_faces=200)
    save(type(bar)(Vc[None], Fc), tmp_path / "cage.obj")
    path = tmp_path / "edit.toml"
    save_spec(load_spec(spec_with({"iterations": 3, "weights": "cotan", "control_mesh": "cage.obj"})), path)
    s = EditSession(bar, spec=path)
    expected = solver_options(load_spec(path), tmp_path)
    assert isinstance(s.editor_options, EditorOptions) and s.editor_options == expected
    assert s.editor_options.control_mesh == tmp_path / "cage.obj"  # resolved against the spec's folder
    assert s.editor().options == expected  # the editor runs with the record itself
    s.set_option("keyframe_init", "linear")
    assert s.editor_options == expected.replace(keyframe_init="linear")
    assert s.editor().keyframe_init == "linear"
    assert s.to_spec()["solver"]["control_mesh"] == "cage.obj"  # saved as the spec wrote it


def test_default_session_options_are_the_default_record(bar):
    assert EditSession(bar).editor_options == EditorOptions()


def test_a_missing_control_mesh_fails_at_load_and_leaves_the_session(bar, tmp_path):
    s = EditSession(bar, spec=spec_with({"iterations": 3}))
    before, opts = s.to_spec(), s.editor_options
    path = tmp_path / "edit.toml"
    save_spec(load_spec(spec_with({"control_mesh": "nowhere.obj"})), path)
    with pytest.raises(SpecError) as e:
        s.load_spec(path)
    msg = str(e.value)
    assert "solver.control_mesh" in msg and "nowhere.obj" in msg and "\n" not in msg
    assert s.to_spec() == before and s.editor_options is opts
    with pytest.raises(SpecError, match=r"solver\.control_mesh: expected an existing mesh file"):
        s.set_option("control_mesh", str(tmp_path / "gone.obj"))
    assert s.to_spec() == before and s.editor_options is opts


def test_restore_puts_the_options_back(bar):
    s = EditSession(bar, spec=spec_with({}))
    snap = s.snapshot()
    s.set_option("iterations", 7)
    assert s.editor_options.iterations == 7
    s.restore(snap)
    assert s.editor_options == EditorOptions() and s.solver == {}
    np.testing.assert_array_equal(s.editor().handles["a"], [0])
