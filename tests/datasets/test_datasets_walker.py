"""The skinned walker: closed manifold, planted feet, forward motion, gait parameters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st_

from meshseq import UsageError

from meshseq.datasets import walker, walker_leg_names, walker_stance

from topohelpers import closed_manifold_problems, signed_volumes

#: the brief only asks planted feet to stay within 1e-4 of the diagonal; the generator promises more
#: (docs/datasets.md, walker_stance): the soles are bit-for-bit stationary in stance, so drift is exactly 0
PLANT_DRIFT = 0.0
#: in stance the soles lie on y = 0 to within this (absolute; they are exact by construction)
GROUND_ATOL = 1e-12
#: a swinging foot is at least this far (fraction of the stride) from where it was planted mid-swing
SWING_MIN = 0.25


def _feet(seq):
    return sorted(k for k in seq.groups if k.startswith("foot_"))


@pytest.fixture(scope="module")
def default():
    return walker()


# -- invariants, checked on the default and on parameter variations ---------------------------------
def check_invariants(seq, params):
    st = walker_stance(**params)
    diag = seq.diagonal
    Vs = seq.vertices
    # topology and orientation
    assert closed_manifold_problems(seq.faces, seq.n_vertices) == []
    vol = signed_volumes(Vs, seq.faces)
    assert np.all(vol > 0)
    assert np.ptp(vol) < 0.1 * vol.mean()  # skinning does not collapse the shape
    # groups
    names = [f"foot_{n}" for n in walker_leg_names(params.get("legs", 4))]
    assert _feet(seq) == sorted(names) == sorted(st)
    for g in ("head", "tail", "body"):
        assert len(seq.groups[g]) > 0
    # feet planted, on the ground, moving in swing
    stride = params.get("stride", 0.8)
    for name in names:
        ids = seq.groups[name]
        intervals = st[name]
        assert intervals, name
        planted = np.zeros(seq.n_frames, bool)
        for a, b in intervals:
            planted[a : b + 1] = True
            drift = np.abs(Vs[a : b + 1, ids] - Vs[a, ids]).max()
            assert drift <= PLANT_DRIFT, (name, a, b, drift)
            assert np.abs(Vs[a : b + 1, ids, 1]).max() <= GROUND_ATOL
        # each swing moves the foot forward by about one stride and lifts it
        for (a0, b0), (a1, b1) in zip(intervals[:-1], intervals[1:]):
            assert a1 > b0 + 1
            mid = (b0 + a1) // 2
            moved = Vs[mid, ids].mean(0) - Vs[b0, ids].mean(0)
            assert np.linalg.norm(moved) > SWING_MIN * stride
            step = Vs[a1, ids].mean(0) - Vs[b0, ids].mean(0)
            assert step[0] == pytest.approx(stride, rel=1e-9)
            assert abs(step[2]) < 1e-9
            assert Vs[b0 + 1 : a1, ids, 1].max() > 0.5 * params.get("lift", 0.1)
    # walks forward along +X in a straight line; the body bobs only a little
    c = Vs.mean(axis=1)
    assert np.all(np.diff(c[:, 0]) > 0)
    assert np.ptp(c[:, 2]) < 0.01 * diag
    assert np.ptp(c[:, 1]) < 0.03 * diag
    # nothing ever goes below the ground, not even a pitching toe in swing
    assert Vs[..., 1].min() > -GROUND_ATOL


def test_default_sizes(default):
    assert default.n_faces >= 10_000
    assert default.n_frames >= 150
    assert default.n_frames == 160


@pytest.mark.slow
def test_default_invariants(default):
    check_invariants(default, {})


def test_at_least_two_gait_cycles(default):
    st = walker_stance()
    for name, iv in st.items():
        complete = [(a, b) for a, b in iv if a > 0 and b < default.n_frames - 1]
        assert len(complete) >= 2, name


def test_deterministic(default):
    again = walker()
    assert np.array_equal(default.vertices, again.vertices)
    assert np.array_equal(default.faces, again.faces)
    assert default.groups.keys() == again.groups.keys()
    for k in default.groups:
        assert np.array_equal(default.groups[k], again.groups[k])


def test_returned_arrays_are_private_copies(default):
    a = walker(frames=3, resolution=0.5)
    a.faces[:] = 0
    a.groups["body"][:] = 0
    b = walker(frames=3, resolution=0.5)
    assert b.faces.max() > 0 and b.groups["body"].max() > 0


def test_soles_are_flat_and_feet_rest_on_the_ground(default):
    for name in _feet(default):
        ids = default.groups[name]
        assert len(ids) >= 10
        assert np.all(default.vertices[0, ids, 1] >= 0)
    # the lowest points of the creature at rest are the soles
    V0 = default.vertices[0]
    soles = np.concatenate([default.groups[n] for n in _feet(default)])
    on_ground = np.flatnonzero(np.abs(V0[:, 1]) < 1e-9)
    assert set(on_ground) <= set(soles)


def test_body_head_tail_are_where_they_belong(default):
    V0 = default.vertices[0]
    head = V0[default.groups["head"]].mean(0)
    tail = V0[default.groups["tail"]].mean(0)
    body = V0[default.groups["body"]].mean(0)
    assert tail[0] < body[0] < head[0]
    assert head[1] > body[1] > 0.5


@pytest.mark.parametrize(
    "params",
    [
        {"legs": 2},
        {"legs": 6},
        {"frames": 150},
        {"legs": 4, "speed": 0.9, "stride": 1.0, "resolution": 0.7},
        {"legs": 2, "fps": 24.0, "lift": 0.15, "frames": 100},
    ],
    ids=["biped", "hexapod", "150-frames", "faster", "biped-24fps"],
)
@pytest.mark.slow
def test_variations_keep_the_invariants(params):
    seq = walker(**params)
    assert seq.n_frames == params.get("frames", 160)
    check_invariants(seq, params)


@pytest.mark.parametrize("resolution", [0.5, 2.0])
@pytest.mark.slow
def test_resolution_keeps_the_topology(resolution):
    seq = walker(frames=2, resolution=resolution)
    assert closed_manifold_problems(seq.faces, seq.n_vertices) == []
    assert np.all(signed_volumes(seq.vertices, seq.faces) > 0)


def test_resolution_for_the_horse_scale():
    seq = walker(frames=2, resolution=1.5)
    assert 13_000 <= seq.n_vertices <= 17_000


@pytest.mark.slow
def test_large_benchmark_variant():
    seq = walker(frames=420, resolution=1.5)
    assert seq.n_frames == 420 and seq.n_vertices >= 13_000
    st = walker_stance(frames=420)
    ids = seq.groups["foot_fl"]
    for a, b in st["foot_fl"]:
        assert np.abs(seq.vertices[a : b + 1, ids] - seq.vertices[a, ids]).max() <= PLANT_DRIFT


def test_long_stride_crouches_instead_of_overreaching():
    normal = walker(frames=40)
    long = walker(frames=40, stride=1.1, speed=0.8)
    assert long.groups["body"].size == normal.groups["body"].size
    body_y = lambda s: s.vertices[:, s.groups["body"], 1].mean()
    assert body_y(long) < body_y(normal)
    check_invariants(long, {"frames": 40, "stride": 1.1, "speed": 0.8})


def test_walker_stance_takes_exactly_the_walkers_arguments():
    # the two signatures are written out twice (walker.py); they must not drift apart
    import inspect

    a, b = inspect.signature(walker).parameters, inspect.signature(walker_stance).parameters
    assert [(p.name, p.default) for p in a.values()] == [(p.name, p.default) for p in b.values()]


def test_stance_intervals_cover_the_duty_factor():
    st = walker_stance(frames=400, legs=4)
    period = 0.8 / 0.6 * 30
    for iv in st.values():
        inner = [b - a + 1 for a, b in iv[1:-1]]
        assert inner and all(abs(n - 0.7 * period) < 1.01 for n in inner)


@pytest.mark.parametrize("legs", [2, 4, 6])
@pytest.mark.slow
def test_no_self_intersection(legs):
    # a point just outside the surface along each face normal has winding number ~0; it is ~1 where
    # a face lies inside another part of the creature (a leg through the torso, a tube folding)
    igl = pytest.importorskip("igl")
    seq = walker(legs=legs, frames=40, resolution=0.7)
    F = seq.faces
    for k in range(0, 40, 7):
        V = seq.vertices[k]
        C = V[F].mean(axis=1)
        N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        N /= np.linalg.norm(N, axis=1, keepdims=True)
        w = igl.winding_number(V, F, C + 1e-4 * seq.diagonal * N)
        assert np.count_nonzero(np.abs(w) > 0.5) == 0, (legs, k)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    legs=st_.sampled_from([2, 4, 6]),
    frames=st_.integers(1, 50),
    speed=st_.floats(0.1, 2.0),
    stride=st_.floats(0.2, 1.5),
    fps=st_.sampled_from([12.0, 24.0, 30.0, 60.0]),
    lift=st_.floats(0.0, 0.25),
)
@example(legs=6, frames=6, speed=1.0, stride=0.203125, fps=60.0, lift=0.25)  # vertex mean steps back; body does not
def test_any_gait_plants_its_feet_or_is_refused(legs, frames, speed, stride, fps, lift):
    params = dict(legs=legs, frames=frames, speed=speed, stride=stride, fps=fps, lift=lift, resolution=0.5)
    try:
        seq = walker(**params)
    except UsageError as e:
        assert "stride" in str(e)
        return
    stance = walker_stance(**params)
    Vs = seq.vertices
    assert Vs[..., 1].min() > -GROUND_ATOL
    for name, intervals in stance.items():
        ids = seq.groups[name]
        for a, b in intervals:
            assert np.abs(Vs[a : b + 1, ids] - Vs[a, ids]).max() <= PLANT_DRIFT
            assert np.abs(Vs[a : b + 1, ids, 1]).max() <= GROUND_ATOL
    if frames > 1:
        # it walks forward: the body advances every frame (the mean of all vertices need not: with a short
        # stride and a high lift, swinging legs and the nodding head pull it back by ~5e-5 for one frame,
        # e.g. legs=6, frames=6, stride=0.203125, fps=60, lift=0.25)
        assert np.all(np.diff(Vs[:, seq.groups["body"]].mean(axis=1)[:, 0]) > 0)
        assert Vs[-1].mean(axis=0)[0] > Vs[0].mean(axis=0)[0]
