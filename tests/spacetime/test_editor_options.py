"""EditorOptions (issue #10): one record of the Editor's options, round trip through the spec, and every
option reaching the Editor on the modes path (pipeline.edit with a [footprints] section)."""

import numpy as np
import pytest

from meshseq import datasets
from meshseq.errors import UsageError
from meshseq.geometry.control import control_mesh
from meshseq.io import save
from meshseq.pipeline import edit_with_report
from meshseq.spacetime import Editor, EditorOptions
from meshseq.spacetime.options import OPTION_NAMES, SPEC_OPTION_NAMES
from meshseq.spec import editor_from_spec, editor_to_spec, load_spec
from meshseq.spec.models import SolverSpec

#: every [solver] key away from its default
NON_DEFAULT = {"weights": "cotan", "keyframe_method": "subspace", "keyframe_init": "subspace", "iterations": 4,
               "refine_iterations": 2, "outside": "linear", "propagation": "local_translation", "chunk_frames": 7,
               "handle_paths": "curve", "volume": "offset", "refine_target": 0.5}


def test_the_spec_solver_table_and_the_record_hold_the_same_options():
    assert set(SolverSpec.model_fields) == set(SPEC_OPTION_NAMES) == set(OPTION_NAMES) - {"backend"}
    assert set(NON_DEFAULT) | {"control_mesh"} == set(SPEC_OPTION_NAMES)


def test_round_trip_spec_options_spec():
    solver = load_spec({"version": 1, "solver": NON_DEFAULT}).solver
    opts = solver.to_options()
    assert {k: getattr(opts, k) for k in NON_DEFAULT} == NON_DEFAULT
    back = SolverSpec.from_options(opts)
    assert back == solver
    # through an Editor and its spec: the same table comes back
    bar = datasets.load("twist_bar", frames=3)
    spec = {"version": 1, "solver": NON_DEFAULT, "handles": {"top": {"group": "top"}, "bottom": {"group": "bottom"}},
            "keyframes": [{"frame": 1, "handles": {"top": {"translate": [0.0, 0.1, 0.0]}}}]}
    ed = editor_from_spec(bar, spec)
    assert ed.options == opts
    out = editor_to_spec(ed)
    assert out["solver"] == NON_DEFAULT
    assert load_spec(out).solver == solver


def test_keyframe_init_resolves_from_the_control_mesh_and_keywords_override_options():
    assert EditorOptions().keyframe_init == "linear"
    assert EditorOptions(control_mesh="cage.obj").keyframe_init == "subspace"
    assert EditorOptions.from_dict({"keyframe_init": "linear"}, control_mesh="cage.obj").keyframe_init == "linear"
    bar = datasets.load("twist_bar", frames=3)
    ed = Editor(bar, {"top": bar.groups["top"]}, iterations=2, options=EditorOptions(iterations=5, outside="none"))
    assert (ed.iterations, ed.outside) == (2, "none")
    ed.keyframe_init = "subspace"  # the studio flips it for a drag preview: replaces the record, validated
    assert ed.options.keyframe_init == "subspace"
    with pytest.raises(UsageError, match=r"^keyframe_init: expected one of 'linear', 'subspace', got 'cubic'$"):
        ed.keyframe_init = "cubic"


@pytest.mark.parametrize("kw, message", [
    ({"weights": "harmonic"}, r"^weights: expected one of 'uniform', 'cotan', got 'harmonic'$"),
    ({"keyframe_method": "fast"}, r"^keyframe_method: expected one of 'als', 'subspace', 'linear', 'two_pass', got 'fast'$"),
    ({"outside": "wrap"}, r"^outside: expected one of 'hold', 'linear', 'none', got 'wrap'$"),
    ({"propagation": "x"}, r"^propagation: expected one of 'rotations', 'local_translation', 'displacement', got 'x'$"),
    ({"handle_paths": "x"}, r"^handle_paths: expected one of 'rotations', 'curve', got 'x'$"),
    ({"volume": "x"}, r"^volume: expected one of 'offset', 'none', got 'x'$"),
    ({"iterations": -1}, r"^iterations: expected a non-negative integer, got -1$"),
    ({"iterations": True}, r"^iterations: expected a non-negative integer, got True$"),
    ({"chunk_frames": 0}, r"^chunk_frames: expected a positive integer, got 0$"),
    ({"refine_iterations": 1.5}, r"^refine_iterations: expected a non-negative integer, got 1.5$"),
    ({"refine_target": -1}, r"^refine_target: expected a non-negative number, got -1$"),
    ({"backend": 3}, r"^backend: expected a backend name, got 3$"),
])
def test_bad_options_are_one_line_usage_errors_from_the_record_and_the_editor(kw, message):
    with pytest.raises(UsageError, match=message):
        EditorOptions(**kw)
    bar = datasets.load("twist_bar", frames=2)
    with pytest.raises(UsageError, match=message):
        Editor(bar, {"top": bar.groups["top"]}, **kw)


# --- the modes path honours every option ----------------------------------------------------------------

FEET = ("foot_fl", "foot_fr", "foot_hl", "foot_hr")


@pytest.fixture(scope="module")
def walker():
    return datasets.load("walker", frames=24, resolution=0.5)


def _footprints_spec(solver):
    return {"version": 1, "solver": {"iterations": 3, **solver},
            "handles": {n: {"group": n} for n in FEET},
            "footprints": {"handles": list(FEET),
                           "edits": [{"handle": "foot_fl", "index": 0, "translate": [0.0, 0.15, -0.1]}]}}


@pytest.fixture(scope="module")
def baseline(walker):
    return edit_with_report(walker, _footprints_spec({}))


#: (option, value, the result must differ from the default's; False: not checked, the result may differ
#: or not); the report says what the Editor ran with
CASES = [("weights", "cotan", True), ("keyframe_method", "linear", True), ("iterations", 1, True),
         ("keyframe_init", "subspace", False), ("volume", "offset", True), ("refine_iterations", 2, False),
         ("outside", "none", False), ("propagation", "local_translation", False), ("handle_paths", "curve", False),
         ("refine_target", 0.0, False), ("chunk_frames", 5, False), ("backend", "scipy", False)]


@pytest.mark.slow
@pytest.mark.parametrize("name, value, differs", CASES, ids=[c[0] for c in CASES])
def test_the_footprints_mode_honours_every_option(walker, baseline, name, value, differs):
    opts = {name: value}
    if name == "backend":  # not a spec key: an option given to the pipeline, as meshseq.edit(..., backend=) does
        out, rep = edit_with_report(walker, _footprints_spec({}), **opts)
    else:
        out, rep = edit_with_report(walker, _footprints_spec(opts))
    assert rep["advanced_mode"] == "footprints"
    assert rep["solver"][name] == value
    moved = float(np.abs(out.vertices - baseline[0].vertices).max())
    if differs:
        assert moved > 1e-9, f"{name} = {value!r} gave the default's result"
    if name == "keyframe_init":
        assert set(rep["keyframe_starts"].values()) != {"linear"}
        assert set(baseline[1]["keyframe_starts"].values()) == {"linear"}


@pytest.mark.slow
def test_the_footprints_mode_honours_control_mesh(walker, tmp_path):
    Vc, Fc = control_mesh(walker.vertices[0], walker.faces)
    path = tmp_path / "cage.obj"
    save(datasets.load("twist_bar", frames=1).replace(vertices=Vc[None], faces=Fc, groups={}), path)
    out, rep = edit_with_report(walker, _footprints_spec({"control_mesh": str(path)}))
    # the control mesh makes the start the subspace one (keyframe_init unset); a footprint edit keys a few
    # frames (the modes propagate, issue 9), so the keyframes start from the subspace solution (with more
    # than SUBSPACE_INIT_MAX_KEYFRAMES the Editor would start linear and say why)
    assert rep["solver"]["keyframe_init"] == "subspace"
    starts = set(rep["keyframe_starts"].values())
    if len(rep["keyframes"]) > 16:
        assert starts == {"linear (more than 16 keyframes)"}
    else:
        # (a keyframe where the frame-0 cage's coordinates go out of range falls back, labelled)
        assert any(s.startswith("subspace") for s in starts), starts
        assert all(s.startswith(("subspace", "linear (fallback")) for s in starts), starts
