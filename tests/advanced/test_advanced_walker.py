"""The advanced modes on the built-in walker (smaller than its defaults), with the issue's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import datasets
from meshseq.advanced import apply
from meshseq.advanced.curves import GroundPath
from meshseq.advanced.footprints import detect_footprints, handle_trajectory
from meshseq.advanced.terrain import make_terrain

FEET = ["foot_fl", "foot_fr", "foot_hl", "foot_hr"]
#: detected footprint boundaries may differ from the generator's stance phases by this many frames
BOUNDARY_FRAMES = 1
#: sole-to-step distance during a footprint, fraction of the diagonal
CONTACT_RTOL = 1e-3
#: foot drift within a footprint, fraction of the diagonal
SKATE_RTOL = 1e-6
#: centroid ground path to target curve, fraction of the curve length
PATH_RTOL = 0.02

PARAMS = dict(frames=48, resolution=0.5)


@pytest.fixture(scope="module")
def walker():
    return datasets.load("walker", **PARAMS)


def _spec(**sections):
    return {"version": 1, "solver": {"iterations": 3}, "handles": {n: {"group": n} for n in FEET + ["body"]},
            **sections}


def test_footprints_match_the_walkers_stance_phases(walker):
    truth = datasets.walker_stance(**PARAMS)
    for n in FEET:
        got = [(f.start, f.end) for f in detect_footprints(walker, walker.groups[n], n)]
        assert got, n
        for a, b in got:
            # overlaps a true stance with both ends within BOUNDARY_FRAMES
            near = [(c, d) for c, d in truth[n] if min(b, d) >= max(a, c)]
            assert len(near) == 1, (n, (a, b), truth[n])
            c, d = near[0]
            assert abs(a - c) <= BOUNDARY_FRAMES and abs(b - d) <= BOUNDARY_FRAMES
        # and every true stance long enough to count is found
        for c, d in truth[n]:
            if d - c + 1 >= 3 + 2 * BOUNDARY_FRAMES:
                assert any(min(b, d) >= max(a, c) for a, b in got), (n, (c, d))


def _skate(seq, ids, a, b):
    c, _ = handle_trajectory(seq.vertices[a:b + 1], ids)
    return float(np.linalg.norm(c - c.mean(0), axis=1).max())


@pytest.mark.slow
def test_walker_on_stairs_sits_on_the_steps_without_skating(walker):
    terr = {"kind": "stairs", "step_height": 0.12, "step_depth": 0.5, "start": 0.9}
    out, rep = apply(walker, _spec(footprints={"handles": FEET, "terrain": terr}))
    T = make_terrain(terr)
    d = walker.diagonal
    climbed = 0
    for n in FEET:
        ids = walker.groups[n]
        for f in rep["footprints"][n]:
            assert _skate(out, ids, f["start"], f["end"]) < SKATE_RTOL * d
            for k in range(f["start"], f["end"] + 1):
                P = out.vertices[k, ids]
                assert abs((P[:, 1] - T.height(P)).min()) < CONTACT_RTOL * d
            climbed = max(climbed, int(T.step_index(np.array([f["position"]]))[0]))
    assert climbed >= 1  # the front feet reached the stairs
    # the body climbs and leans into the climb: the head rises more than the tail
    rise = lambda g: out.vertices[-1, walker.groups[g], 1].mean() - walker.vertices[-1, walker.groups[g], 1].mean()
    assert rise("body") > 0.05 and rise("head") > rise("tail") + 0.05
    assert rep["body_rotation_max_degrees"] > 2.0


@pytest.mark.slow
def test_walker_follows_a_curve_without_skating(walker):
    pts = [[0.0, 0.0], [0.4, 0.0], [0.8, 0.15], [1.1, 0.4]]
    out, rep = apply(walker, _spec(path={"points": pts, "feet": FEET, "hold": ["body"]}))
    curve = GroundPath.fit(np.array(pts))
    assert curve.distance(out.vertices.mean(1)).max() < PATH_RTOL * curve.length
    for n in FEET:
        for f in rep["footprints"][n]:
            assert _skate(out, walker.groups[n], f["start"], f["end"]) < SKATE_RTOL * walker.diagonal
    # heading at the end follows the curve's end tangent (about 40 degrees left of +X)
    t = curve.tangent([curve.length])[0]
    head = out.vertices[-1, walker.groups["head"]].mean(0) - out.vertices[-1, walker.groups["tail"]].mean(0)
    head[1] = 0
    assert np.dot(head / np.linalg.norm(head), t) > 0.9
