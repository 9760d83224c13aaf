"""Mixing another kind of motion (paper §4.3) on real data: the gallop's head from the collapsing horse.

A trajectory fit between different motions is arbitrary: the collapse's falling head fitted rigidly onto
the gallop's head loop turns by more than 90° and the head rises.  ``align="rest"`` fits nothing: the
gallop's head starts where it is at frame 0 and moves by the collapse's displacement since its frame 0
(checked against an independent linear resampling of the collapse's head centroid).  Targets only (no
solve): the handles land exactly on their targets (tests/advanced/test_mutants_mixing.py)."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import load
from meshseq.modes.footprints.detect import handle_trajectory
from meshseq.modes.mixing import mixing_targets, resample_trajectory
from meshseq.spacetime.handles import select_handles
from meshseq.spec import load_spec

from shared_data import data_path

pytestmark = pytest.mark.realdata

HEAD = {"head": {"sphere": {"frame": 0, "center": [0.073, 1.30, 0.568], "radius": 0.12}}}


@pytest.fixture(scope="module")
def horses():
    gallop = load(data_path("horse_gallop", "obj"))
    d = np.load(data_path("horse_collapse", "horse_collapse.npz"))
    return gallop, d["vertices"][:24].astype(float)


def test_rest_alignment_makes_the_gallops_head_fall_like_the_collapses(horses):
    gallop, C = horses
    spec = load_spec({"version": 1, "handles": HEAD})
    ht = select_handles(spec.handles, gallop)["head"]
    hs = np.flatnonzero(np.linalg.norm(C[0] - [0.073, 1.30, 0.568], axis=1) <= 0.12)  # the same sphere
    T = gallop.n_frames
    tt = {"head": handle_trajectory(gallop.vertices, ht)}
    st = {"head": resample_trajectory(*handle_trajectory(C, hs), T)}
    cs = C[:, hs].mean(1)
    x = np.linspace(0, len(C) - 1, T)
    cs_T = np.stack([np.interp(x, np.arange(len(C)), cs[:, j]) for j in range(3)], 1)
    _, rest, _ = mixing_targets(tt, st, [("head", "head")], "rest")
    want = tt["head"][0][0] + (cs_T - cs_T[0])
    assert np.abs(rest["head"] - want).max() < 1e-9
    drop = rest["head"][0, 1] - rest["head"][-1, 1]
    assert drop > 0.3  # the collapse's head sags 0.35 over its first 24 frames
    _, rigid, fits = mixing_targets(tt, st, [("head", "head")], "rigid")
    R = np.array(fits["head"]["rotation"])
    assert np.degrees(np.arccos(np.clip(R[1, 1], -1, 1))) > 90  # the fit turns the up axis over
    assert rigid["head"][-1, 1] > rigid["head"][0, 1]  # and the head rises instead of falling


HOLD = {"front_hoof": {"sphere": {"frame": 0, "center": [-0.117, 0.015, 0.095], "radius": 0.07}},
        "hind_hooves": {"sphere": {"frame": 0, "center": [0.10, 0.047, -0.726], "radius": 0.09}}}


@pytest.mark.slow
def test_the_collapse_mixed_onto_the_gallop_folds_nothing_at_its_keyframes(horses):
    """The solve, default settings (benchmarks/bench_modes.py "horse mixing collapse"): with the hooves held
    the sinking head bends the front leg just above the held hoof, and the keyframe ALS folded up to 53
    triangles there (keyframe 47); its own repair (rotation smoothing) does not undo them, the in-between
    frames' local repair, which the modes run on their keyframes too, does (one triangle is left at frame 41).
    The volume is 0.95 - 1.00 of the gallop's: the collapse itself keeps 0.945 - 1.013 of its own."""
    from meshseq import MeshSequence
    from meshseq.modes.mixing import mix
    from meshseq.spacetime.quality import measure

    gallop, C = horses
    h = select_handles(load_spec({"version": 1, "handles": {**HEAD, **HOLD}}).handles, gallop)
    hs = {"head": np.flatnonzero(np.linalg.norm(C[0] - [0.073, 1.30, 0.568], axis=1) <= 0.12)}
    d = np.load(data_path("horse_collapse", "horse_collapse.npz"))
    src = MeshSequence(C, d["faces"])
    out, rep = mix(gallop, h, src, hs, [("head", "head")], align="rest", hold=["front_hoof", "hind_hooves"])
    assert rep["advanced_keys"] == "propagate"
    q = measure(gallop, out, rep["keyframes"])
    fo = q["folded_faces"]["beyond_input"]
    assert max(fo["per_frame"][k] for k in rep["keyframes"]) == 0, fo
    assert fo["max"] <= 1, fo
    assert q["edge_stretch"]["p99_max"] <= 0.3
    assert q["distortion"]["inbetween_over_keyframes"] <= 1.5
    assert q["jitter"]["ratio"] <= 1.05
    assert 0.945 <= q["volume_ratio"]["min"] and q["volume_ratio"]["max"] <= 1.03
