"""Rotation-following handle paths (spacetime/paths.py) and the volume correction (spacetime/volume.py),
against independent computations; each test goes red when its stage is removed."""

import numpy as np
import pytest

from meshseq.geometry import one_rings
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime import paths as P
from meshseq.spacetime.volume import VolumeCorrection


def _bent_bar_edit(bar, paths, **kw):
    h = {"bottom": bar.groups["bottom"], "top": bar.groups["top"]}
    ed = Editor(bar, h, iterations=8, handle_paths=paths, **kw)
    ed.set_keyframe(2, {"top": HandleTarget(translate=[0.6, 0.0, 0.2])})
    ed.set_keyframe(9, {"top": HandleTarget(translate=[-0.4, 0.3, 0.0])})
    return ed, ed.propagate()


def _centroids(seq_or_V, ids):
    V = getattr(seq_or_V, "vertices", seq_or_V)
    return V[:, ids].mean(axis=1)


def test_rotation_paths_keep_the_targets_and_rigid_handles(bar):
    # (that they lower the in-between distortion is a real-data claim: test_quality_realdata; on this
    # bar, bent two different ways at two keys, they do not: 1.1x eq. (5)'s mean in-between distortion)
    ed, rot = _bent_bar_edit(bar, "rotations")
    assert ed.paths_fallback is None
    _, cur = _bent_bar_edit(bar, "curve")
    assert not np.allclose(rot.sequence.vertices, cur.sequence.vertices)
    # the keyframes are the same solves: both reach the targets exactly
    assert np.allclose(rot.sequence.vertices[[2, 9]], cur.sequence.vertices[[2, 9]])
    assert rot.report["constraint_error"]["max"] < 1e-9
    # the top handle stays rigid (its edge lengths are the input's)
    top = bar.groups["top"]
    D = lambda V: np.linalg.norm(V[:, top[:, None]] - V[:, top[None, :]], axis=-1)
    assert np.abs(D(rot.sequence.vertices) - D(bar.vertices)).max() < 1e-9


def test_rotation_paths_meet_the_keyframes_without_a_jump(bar, monkeypatch):
    # the interpolated keyframe gaps carry the free path onto the targets: the top's centroid moves
    # from frame 1 to 2 to 3 as smoothly as the input's does; without the gaps it jumps at the key
    top = bar.groups["top"]

    def kink(res):
        c = _centroids(res.sequence, top) - _centroids(bar, top)
        return np.linalg.norm(c[3] - 2 * c[2] + c[1]) + np.linalg.norm(c[10] - 2 * c[9] + c[8])

    ok = kink(_bent_bar_edit(bar, "rotations")[1])
    orig = P.RotationPaths.targets

    def no_gap(self, ts, Vs_t, rhs, C_t):
        self.gaps = np.zeros_like(self.gaps)
        return orig(self, ts, Vs_t, rhs, C_t)

    monkeypatch.setattr(P.RotationPaths, "targets", no_gap)
    broken = kink(_bent_bar_edit(bar, "rotations")[1])
    assert broken > 2 * ok


def test_smooth_deviation_is_the_penalized_least_squares_solution():
    rng = np.random.default_rng(3)
    T = 11
    dev = rng.normal(size=(T, 2, 3))
    free = np.ones(T, bool)
    free[[0, 4, 10]] = False
    w = 0.7
    got = P.smooth_deviation(dev, free, w)
    # independent: dense least squares over the free frames, zeros elsewhere
    f = np.flatnonzero(free)
    D2 = np.zeros((T - 2, T))
    for t in range(T - 2):
        D2[t, t:t + 3] = [1, -2, 1]
    A = np.vstack([np.eye(T)[f], np.sqrt(w) * D2])
    for col in range(6):
        y = dev.reshape(T, -1)[:, col]
        rhs = np.concatenate([y[f], np.zeros(T - 2)])
        x = np.zeros(T)
        x[f] = np.linalg.lstsq(A[:, f], rhs, rcond=None)[0]
        assert np.allclose(got.reshape(T, -1)[:, col], x, atol=1e-10)
    assert np.all(got[~free] == 0)
    assert np.array_equal(P.smooth_deviation(dev, free, 0.0)[free], dev[free])


def _box_volume(V, F):
    # divergence theorem, written out here (not quality.volumes)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.sum(a * np.cross(b, c)) / 6.0)


def test_volume_offset_restores_the_input_volume_and_keeps_handles(bar):
    V = bar.vertices[:3]
    F = bar.faces
    con = np.concatenate([bar.groups["bottom"], bar.groups["top"]])
    c = V.mean(axis=1, keepdims=True)
    U = c + (V - c) * np.array([0.97, 1.0, 0.97])  # thinned: about 6 % of the volume lost
    U[:, con] = V[:, con]
    fix = VolumeCorrection(F, bar.n_vertices, con, one_rings(F, bar.n_vertices), diagonal=10.0)
    out, s = fix.apply(V, U)
    for t in range(3):
        assert _box_volume(out[t], F) == pytest.approx(_box_volume(V[t], F), rel=1e-6)
        assert _box_volume(U[t], F) < 0.97 * _box_volume(V[t], F)
    assert np.array_equal(out[:, con], V[:, con])
    assert np.all(s > 0)
    # the offset ramps up away from the handles: one ring next to a handle moves less than the middle
    mid = bar.groups["middle"]
    step = np.linalg.norm(out - U, axis=2)
    assert step[:, mid].max() > 0
    assert np.all(fix.w[con] == 0) and fix.w[mid].max() == 1.0


def test_volume_option_in_the_editor(bar):
    _, none = _bent_bar_edit(bar, "rotations")
    _, fixed = _bent_bar_edit(bar, "rotations", volume="offset")
    q0, q1 = none.report["quality"]["volume_ratio"], fixed.report["quality"]["volume_ratio"]
    dev = lambda q: np.abs(np.array(q["per_frame"]) - 1.0)
    # every frame closer to the input's volume; exactly on it unless the offset hit MAX_OFFSET
    assert np.all(dev(q1) <= dev(q0) + 1e-12) and dev(q1).sum() < 0.5 * dev(q0).sum()
    assert np.count_nonzero(dev(q1) < 1e-6) >= bar.n_frames // 2
    assert fixed.report["constraint_error"]["max"] < 1e-9


def test_refinement_counts_follow_the_excess_and_ramp_to_the_neighbours():
    from meshseq.spacetime.refine import RAMP, RATE, REFINE_MAX, iteration_counts

    T = 12
    frames = np.array([1, 2, 3, 4, 5, 7, 8, 9, 10])  # 0, 6, 11 are keyframes
    d = np.full(frames.size, 1.0)
    d[frames == 8] = 1.0 / RATE ** 3 + 1e-9  # needs 4 iterations (3 would leave it just above)
    d[frames == 3] = 1e6  # capped
    k = iteration_counts(d, frames, 1.0, T)
    assert k[8] == 4 and k[3] == REFINE_MAX
    assert k[7] == k[9] == 4 - RAMP and k[10] == 0  # the ramp, 2 per frame
    assert k[2] == k[4] == REFINE_MAX - RAMP and k[1] == k[5] == REFINE_MAX - 2 * RAMP
    assert k[0] == k[6] == k[11] == 0  # keyframes are never refined
    assert not iteration_counts(np.full(frames.size, 0.9), frames, 1.0, T).any()


def test_free_handle_positions_equal_a_solve_with_them_unpinned(bar):
    # the Schur-complement shortcut against the plain solve of the system with only the held set pinned
    import scipy.sparse.linalg as spla

    from meshseq.spacetime.reconstruct import FrameSystem

    bottom, top = bar.groups["bottom"], bar.groups["top"]
    con = np.union1d(bottom, top)
    sys_ = FrameSystem(bar.faces, bar.n_vertices, con, "uniform")
    rng = np.random.default_rng(5)
    V = bar.vertices[:2]
    b = sys_.rhs(sys_.matrices(None), V, None) + rng.normal(scale=0.01, size=(bar.n_vertices, 2, 3))
    fh = P._FreeHandles(sys_, top[::-1].copy())  # any order of the moved vertices
    got = fh.positions(b, V[:, bottom])
    L = sys_.matrices(None)[2].tocsr()
    free = np.setdiff1d(np.arange(bar.n_vertices), bottom)
    for t in range(2):
        rhs = b[free, t] - L[free][:, bottom] @ V[t, bottom]
        x = spla.spsolve(L[free][:, free].tocsc(), rhs)
        want = x[np.searchsorted(free, top[::-1])]
        assert np.allclose(got[t], want, atol=1e-9)


def test_refine_where_needed_lowers_only_the_frames_above_the_limit(bar):
    from meshseq.spacetime.quality import sampled_distortion
    from meshseq.spacetime.refine import iteration_counts, refine_where_needed

    ed, res = _bent_bar_edit(bar, "curve", refine_target=0)
    out = res.sequence.vertices.copy()
    Vs = bar.vertices
    keys = np.array([2, 9])
    todo = np.array([t for t in range(bar.n_frames) if t not in (2, 9)])
    ids = np.arange(0, bar.n_vertices, 1, dtype=np.int64)
    sys_ = ed.system
    d0 = sampled_distortion(Vs, out, sys_.rings, ids)
    target = 0.5  # half the keyframes' largest: this bar has frames on both sides of it
    limit = target * d0[keys].max()
    assert (d0[todo] > limit).any() and (d0[todo] <= limit).any()  # both kinds of frame
    before = out.copy()
    info = refine_where_needed(sys_, Vs, out, todo, keys, target, 4, ids)
    assert info["limit"] == pytest.approx(limit)
    assert np.array_equal(info["iterations"], iteration_counts(d0[todo], todo, limit, bar.n_frames))
    d1 = sampled_distortion(Vs, out, sys_.rings, ids)
    its = info["iterations"]
    assert its.any()
    assert np.all(d1[its > 0] < d0[its > 0])  # refined frames improve
    assert np.array_equal(out[its == 0], before[its == 0])  # the rest (and the keys) are untouched
    # the same with the estimates handed in (what the editor does when the report measures them)
    out2 = before.copy()
    info2 = refine_where_needed(sys_, Vs, out2, todo, keys, target, 4, ids, estimates=d0)
    assert np.array_equal(info2["iterations"], its) and np.allclose(out2, out)
