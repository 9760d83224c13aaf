"""The local fold repair of in-between frames (refine.LocalRepair, refine.repair_frames; issue 9): a fold is
undone on a patch around it, the rest of the frame held; the window reaches across chunk boundaries; the
module constants are read when the repair runs; the report times it.  Each test fails when its stage is removed or reversed.

Folds are counted here from scratch (meshhelpers: face normals of the input against the output)."""

import numpy as np

from meshseq.datasets import twist_bar
from meshseq.geometry import one_rings
from meshseq.pipeline import edit_with_report
from meshseq.spacetime import refine
from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.refine import FOLD_WINDOW, repair_frames, repair_folds

from meshhelpers import flipped_triangles as _folds, folds_beyond_input, rot_x as _rot_x


def _long_bar():
    """A bar long enough that a patch around a fold in its middle leaves most of it outside."""
    return twist_bar(frames=12, angle=60.0, cross_divisions=4, length_divisions=40)


def _system(bar):
    return FrameSystem(bar.faces, bar.n_vertices, np.concatenate([bar.groups["bottom"], bar.groups["top"]]))


def _turned(sys_, V, angle, k=10):
    """``V`` reconstructed with the rotations of ``k`` vertices near its middle turned by ``angle``."""
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0), axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:k]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = _rot_x(angle)
    return sys_.solve(V[None], R[None], V[None, sys_.constrained])[0], patch


def _ring_distance(F, n, seeds):
    """Edge-hop distance of every vertex from ``seeds`` (breadth first, written out)."""
    ip, ind = one_rings(F, n)
    D = np.full(n, -1)
    D[seeds] = 0
    front = list(seeds)
    while front:
        nxt = []
        for v in front:
            for u in ind[ip[v]:ip[v + 1]]:
                if D[u] < 0:
                    D[u] = D[v] + 1
                    nxt.append(u)
        front = nxt
    return D


def test_a_fold_is_undone_on_a_patch_and_the_rest_of_the_frame_is_held():
    bar = _long_bar()
    Vs, F = bar.vertices, bar.faces
    sys_ = _system(bar)
    out = Vs.copy()
    t = 6
    out[t], patch = _turned(sys_, Vs[t], np.pi)
    assert folds_beyond_input(Vs, out, F, [t])[0] > 0
    before = out.copy()
    changed, left = repair_frames(sys_, Vs, out, np.array([t]), 4)
    assert changed.tolist() == [t] and left[t] == 0
    assert folds_beyond_input(Vs, out, F, [t])[0] == 0 and _folds(Vs[t], out[t], F) == 0
    moved = np.abs(out[t] - before[t]).max(axis=1) > 0
    # the folded triangles are around ``patch``: nothing beyond the largest patch the repair may grow to
    # moves (a whole-frame solve moves every free vertex), and most of the bar stays bit for bit
    reach = (refine.FOLD_RING + refine.FOLD_GROW + refine.PATCH_MARGIN * 2 ** refine.FOLD_GROW + 3)
    D = _ring_distance(F, bar.n_vertices, patch)
    assert not moved[D > reach].any()
    assert moved.mean() < 0.5, moved.mean()
    assert np.array_equal(out[t, sys_.constrained], Vs[t, sys_.constrained])


def test_the_window_reaches_across_chunk_boundaries():
    # a fold at t0 smooths the frames within FOLD_WINDOW on both sides even when they fall in other chunks
    # of ``step`` frames (the former repair acted within a chunk only: frames after a boundary kept a pop)
    bar = _long_bar()
    Vs, F = bar.vertices, bar.faces
    T = Vs.shape[0]
    sys_ = _system(bar)
    out = Vs.copy()
    for t in range(1, T - 1):
        out[t] = _turned(sys_, Vs[t], np.pi / 3)[0]
        assert _folds(Vs[t], out[t], F) == 0
    t0 = 6
    out[t0] = _turned(sys_, Vs[t0], np.pi)[0]
    before = out.copy()
    changed, left = repair_frames(sys_, Vs, out, np.arange(1, T - 1), 2)  # chunks [1 2] [3 4] [5 6] [7 8] ...
    moved = np.abs(out - before).max(axis=(1, 2))
    assert left[t0] == 0 and _folds(Vs[t0], out[t0], F) == 0
    near = [t for t in range(1, T - 1) if 0 < abs(t - t0) <= FOLD_WINDOW]
    far = [t for t in range(1, T - 1) if abs(t - t0) > FOLD_WINDOW]
    # both neighbours move with the repaired frame (t0 + 1 is in the next chunk): not a constant the test
    # follows, the coherence asked for
    assert moved[t0 - 1] > 0 and moved[t0 + 1] > 0, moved
    assert all(moved[t] > 0 for t in near), moved
    assert all(moved[t] == 0 for t in far), moved
    assert all(_folds(Vs[t], out[t], F) == 0 for t in range(T))


def test_the_module_constants_are_read_when_the_repair_runs(monkeypatch):
    # FOLD_RING was bound as a default argument: setting it at run time changed nothing
    bar = _long_bar()
    Vs, F = bar.vertices, bar.faces
    sys_ = _system(bar)
    V = Vs[6]
    U = _turned(sys_, V, np.pi)[0]

    def run():
        return repair_folds(sys_, V[None], U[None], lambda rows, X: np.stack(
            [np.einsum("fi,fi->f", np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]),
                       np.cross(x[F[:, 1]] - x[F[:, 0]], x[F[:, 2]] - x[F[:, 0]])) < 0 for x in X]), rounds=1)[0]

    a = run()
    monkeypatch.setattr(refine, "FOLD_RING", 1)
    b = run()
    assert not np.allclose(a, b)
    # the local repair reads its constants too: no rounds, no change
    out = Vs.copy()
    out[6] = U
    monkeypatch.setattr(refine, "FOLD_ROUNDS_LOCAL", 0)
    repair_frames(sys_, Vs, out, np.array([6]), 4)
    assert np.array_equal(out[6], U)


def test_the_patch_solve_reproduces_a_global_solve_for_the_same_rotations():
    # the patch system is eq. (1) restricted to the patch, the rest held: fed the rotations a whole-frame
    # solve used, it gives back that solve's positions (independent: FrameSystem.solve, one sparse solve)
    bar = _long_bar()
    Vs = bar.vertices
    sys_ = _system(bar)
    t = 6
    U0, patch = _turned(sys_, Vs[t], np.pi / 2)
    R = sys_.rotations(Vs[t : t + 1], U0[None])
    U = sys_.solve(Vs[t : t + 1], R, U0[None, sys_.constrained])[0]
    rep = refine.LocalRepair(sys_, Vs)
    sm = np.zeros(bar.n_vertices, bool)
    sm[patch] = True
    lay = refine._Layout(rep, sm, 2, 2)
    rng = np.random.default_rng(3)
    X = U.copy()
    X[lay.P] += 0.05 * rng.normal(size=(lay.P.size, 3))  # the patch's start does not matter
    got = rep.solve(lay, t, X, R[0][lay.Q])
    assert np.abs(got - U).max() < 1e-10


# ---------------------------------------------------------------- on the short twisted bar (conftest ``bar``)
def _folded_bar(sys_, V, k=6):
    """``V`` reconstructed with the rotations of ``k`` vertices near its middle turned by 180 degrees."""
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0), axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:k]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = _rot_x(np.pi)
    return sys_.solve(V[None], R[None], V[None, sys_.constrained])[0]


def test_sequence_repair_unfolds_the_folded_frame_and_leaves_its_neighbours_unfolded(bar):
    Vs, F = bar.vertices, bar.faces
    sys_ = _system(bar)
    out = Vs.copy()
    out[5] = _folded_bar(sys_, Vs[5])
    assert _folds(Vs[5], out[5], F) > 0
    frames = np.arange(1, Vs.shape[0] - 1)
    changed, left = repair_frames(sys_, Vs, out, frames, 4)
    assert 5 in changed.tolist() and left.sum() == 0
    assert all(_folds(Vs[t], out[t], F) == 0 for t in range(Vs.shape[0]))
    # frames outside ``frames`` are never touched; handles stay put
    assert np.array_equal(out[0], Vs[0]) and np.array_equal(out[-1], Vs[-1])
    assert np.array_equal(out[:, sys_.constrained], Vs[:, sys_.constrained])


def test_sequence_repair_ignores_triangles_the_input_turns_over_itself(bar):
    # the input flips the patch between frames 4 and 5 (frame 5 is the folded reconstruction of frame 4):
    # the output at 4, folded like the input at 5, is no fold "beyond the input's" and is left as it is
    Vs = bar.vertices.copy()
    F = bar.faces
    sys_ = _system(bar)
    Vs[5] = _folded_bar(sys_, Vs[4])
    out = Vs.copy()
    out[4] = Vs[5]
    assert _folds(Vs[4], out[4], F) > 0
    before = out.copy()
    changed, left = repair_frames(sys_, Vs, out, np.array([4]), 4)
    assert changed.size == 0 and left[4] == 0
    assert np.array_equal(out, before)


def test_report_times_the_fold_repair_as_part_of_the_reconstruction(bar):
    top = bar.vertices[0, bar.groups["top"]].mean(0)
    spec = {"version": 1,
            "handles": {"tip": {"sphere": {"frame": 0, "center": top.tolist(), "radius": 0.3}},
                        "base": {"group": "bottom"}},
            "keyframes": [{"frame": 6, "handles": {"tip": {"translate": [0.2, 0, 0]}}}]}
    t = edit_with_report(bar, spec, report=False)[1]["timings"]
    assert 0.0 <= t["fold_repair"] <= t["reconstruction"] <= t["total"]
    assert "fold_repair" not in edit_with_report(bar, spec, report=False, refine_target=0)[1]["timings"]


def test_the_patch_rotations_are_the_whole_frame_fit_on_the_patch():
    # a repair round's local step is ALS's: the rotations fitted on the patch's vertices Q (their full
    # one-rings) equal those a whole-frame fit gives them (independent: FrameSystem.rotations), for every
    # frame of a run (the rest-shape edges are cached per frame) -- not smoothed, not the identity
    bar = _long_bar()
    Vs = bar.vertices
    sys_ = _system(bar)
    rep = refine.LocalRepair(sys_, Vs)
    U6, patch = _turned(sys_, Vs[6], np.pi / 2)
    U7, _ = _turned(sys_, Vs[7], np.pi / 3)
    sm = np.zeros(bar.n_vertices, bool)
    sm[patch] = True
    lay = refine._Layout(rep, sm, 2, 2)
    for t, U in ((6, U6), (7, U7), (6, U6)):
        want = sys_.rotations(Vs[t : t + 1], U[None])[0][lay.Q]
        got = rep.rotations(lay, t, U)
        assert np.abs(got - want).max() < 1e-9
        assert np.abs(got - np.eye(3)).max() > 0.1  # the turned patch is in Q
