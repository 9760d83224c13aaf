"""The fold repair's temporal window (refine.FOLD_WINDOW): a fold at one frame also smooths the same
triangles' neighbourhoods in the edited frames within FOLD_WINDOW of it, so neighbouring frames move
together (no pop at the repaired frame), and frames further away are left as they are.

Fails when the window's seeding of neighbouring frames is removed (the neighbours then stay untouched)
or widened without bound (the far frames then change too)."""

import numpy as np

from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.refine import FOLD_WINDOW, repair_frames

from meshhelpers import flipped_triangles as _folds, rot_x as _rot_x


def _turned(sys_, V, angle, k=6):
    """``V`` reconstructed with the rotations of ``k`` vertices near its middle turned by ``angle``."""
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0), axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:k]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = _rot_x(angle)
    return sys_.solve(V[None], R[None], V[None, sys_.constrained])[0]


def test_a_fold_smooths_its_neighbouring_frames_within_the_window_only(bar):
    Vs, F = bar.vertices, bar.faces
    T = Vs.shape[0]
    con = np.concatenate([bar.groups["bottom"], bar.groups["top"]])
    sys_ = FrameSystem(F, bar.n_vertices, con)
    t0 = 5
    assert T > t0 + FOLD_WINDOW + 2
    out = Vs.copy()
    # every edited frame has the patch turned by 60 degrees (no fold), frame t0 by 180 (folded)
    for t in range(1, T - 1):
        out[t] = _turned(sys_, Vs[t], np.pi / 3)
        assert _folds(Vs[t], out[t], F) == 0
    out[t0] = _turned(sys_, Vs[t0], np.pi)
    assert _folds(Vs[t0], out[t0], F) > 0
    before = out.copy()
    # one chunk for all frames: the window acts within a chunk of ``step`` frames (a chunk without a
    # fold of its own keeps its frames as they are, its best round being the untouched one)
    changed, left = repair_frames(sys_, Vs, out, np.arange(1, T - 1), T)
    diag = np.linalg.norm(np.ptp(Vs[0], axis=0))
    moved = np.abs(out - before).max(axis=(1, 2)) / diag
    near = [t for t in range(1, T - 1) if 0 < abs(t - t0) <= FOLD_WINDOW]
    far = [t for t in range(1, T - 1) if abs(t - t0) > FOLD_WINDOW]
    assert left[t0] == 0 and _folds(Vs[t0], out[t0], F) == 0
    assert all(moved[t] > 1e-4 for t in near), moved[near]
    assert all(moved[t] == 0 for t in far), moved[far]
