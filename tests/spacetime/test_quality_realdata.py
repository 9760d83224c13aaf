"""Default-setting edits of real sequences (../shared/data, skipped where absent) against the issue-9 bars.

The specs (examples/quality/) hold only [handles] and [[keyframes]].  The bars are asserted as bars, the
fold bar (no triangle folded beyond the input's own) with a count written out here in numpy
(meshhelpers.folds_beyond_input), not the library's; all folds, the input's own flips included, at the
measured level plus a margin (see docs/benchmarks.md "quality").  Each default stage of the
second pass (rotation-following handle paths, refinement where needed) has a test that fails without it.
"""

from pathlib import Path

import pytest

import meshseq
from meshseq.pipeline import edit_with_report
from meshseq.spec import load_spec
from meshseq.spacetime.quality import measure

from meshhelpers import folds_beyond_input
from shared_data import data_path
from meshseq.spacetime import refine

pytestmark = pytest.mark.realdata
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "quality"


def _check(seq, spec, vol, p99, jit, folds, ratio, beyond=None, **options):
    out, rep = edit_with_report(seq, spec, **options)
    frames = [k.frame for k in spec.keyframes]
    q = measure(seq, out, frames)  # afresh, every vertex and edge
    assert set(rep["keyframe_starts"]) == {str(f) for f in frames}
    assert vol[0] <= q["volume_ratio"]["min"] and q["volume_ratio"]["max"] <= vol[1]
    assert q["edge_stretch"]["p99_max"] <= p99
    assert q["jitter"]["ratio"] <= jit and q["jitter"]["moved_ratio"] <= jit
    assert q["folded_faces"]["max"] <= folds
    assert q["distortion"]["inbetween_over_keyframes"] <= ratio
    if beyond is not None:
        assert q["folded_faces"]["beyond_input"]["max"] <= beyond
        assert folds_beyond_input(seq.vertices, out.vertices, seq.faces).max() <= beyond
    # the report's own (incremental, sampled) figures agree with the fresh measurement
    rq = rep["quality"]
    assert rq["folded_faces"]["per_frame"] == q["folded_faces"]["per_frame"]
    assert abs(rq["volume_ratio"]["min"] - q["volume_ratio"]["min"]) < 1e-9
    assert abs(rq["edge_stretch"]["p99_max"] - q["edge_stretch"]["p99_max"]) < 0.02
    return q


def test_horse_default_edit_meets_the_bars():
    seq = meshseq.load(data_path("horse_gallop", "obj"))
    # measured: volume 0.994-1.000, p99 0.083, jitter 1.024/1.026, folds 3 (0 beyond the input's; 1 before
    # the local fold repair, a cap triangle next to keyframes 6 and 30), 1.16
    _check(seq, load_spec(EXAMPLES / "horse_head_hoof.toml"), (0.97, 1.03), 0.3, 1.05, 4, 1.5, beyond=0)


def test_horse_fold_needs_the_stiffened_patch(monkeypatch):
    # the cap triangle folded at frames 5 and 29 (in-between, input max angle 170 deg): smoothing the
    # rotations alone does not undo it, stiffening its edges in the patch solve does (refine.FOLD_STIFF)
    seq = meshseq.load(data_path("horse_gallop", "obj"))
    spec = load_spec(EXAMPLES / "horse_head_hoof.toml")
    monkeypatch.setattr(refine, "FOLD_STIFF", 1.0)
    out = edit_with_report(seq, spec, report=False)[0]
    assert folds_beyond_input(seq.vertices, out.vertices, seq.faces).max() >= 1


def test_elephant_default_edit_meets_the_bars():
    seq = meshseq.load(data_path("elephant_gallop", "elephant_gallop.npz"))
    # measured: volume 0.999-1.003, p99 0.152, jitter 1.023/1.025, in-between/key 1.00; folds beyond the
    # input's 0 (1 before the local fold repair: a sliver, min angle 0.03 deg, at frame 46)
    _check(seq, load_spec(EXAMPLES / "elephant_head.toml"), (0.97, 1.03), 0.3, 1.05, 2, 1.5, beyond=0)


def test_horse_without_the_rotation_paths_misses_the_distortion_bar():
    # the stage the default relies on: with eq. (5) paths (and no refinement) the in-between frames are
    # 2.6-4.2x the keyframes' distortion, with refinement where needed alone still above the bar
    seq = meshseq.load(data_path("horse_gallop", "obj"))
    spec = load_spec(EXAMPLES / "horse_head_hoof.toml")
    frames = [k.frame for k in spec.keyframes]
    for opts in ({"handle_paths": "curve", "refine_target": 0}, {"handle_paths": "curve"}):
        out = edit_with_report(seq, spec, report=False, **opts)[0]
        assert measure(seq, out, frames)["distortion"]["inbetween_over_keyframes"] > 1.8


def test_cow_default_edit_meets_the_bars_and_needs_the_refinement():
    seq = meshseq.load(data_path("elastic_cow", "elastic_cow.mdd"), faces=data_path("elastic_cow", "elastic_cow.obj"))
    spec = load_spec(EXAMPLES / "cow_head.toml")
    # measured: volume 0.978-1.005, p99 0.075, jitter 1.000, folds 2 (0 beyond the input's), 1.28
    _check(seq, spec, (0.97, 1.03), 0.3, 1.05, 4, 1.5, beyond=0)
    out = edit_with_report(seq, spec, report=False, refine_target=0)[0]
    assert measure(seq, out, [k.frame for k in spec.keyframes])["distortion"]["inbetween_over_keyframes"] > 2.0


def test_crane_default_edit_every_other_frame():
    seq = meshseq.load(data_path("crane", "crane.pc2"))[::2]  # 88 frames: keeps the test short
    spec = load_spec(EXAMPLES / "crane_hand_raise.json").to_dict()
    for k in spec["keyframes"]:
        k["frame"] //= 2
    # measured (issue 9, fourth pass): jitter 1.001, in-between/key 1.13; folds 4 (2 beyond the input's
    # with whole-frame repair rounds; 0 with the local repair, refine.LocalRepair): the fold bar asserted
    _check(seq, load_spec(spec), (0.97, 1.03), 0.3, 1.05, 5, 1.5, beyond=0)
