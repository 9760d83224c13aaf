"""The keyframe fold repair's near-fold rounds (refine.repair_folds(near=True), issue 9): a triangle a keyframe
turns almost over (past arccos refine.NEAR_COS from the input's normal) is undone there, since the in-between
frames that carry the keyframe's rotations in their own local frames tip it over.  Near folds and folds are
counted here from scratch (normals of the input against the output)."""

import numpy as np

from meshseq.datasets import twist_bar
from meshseq.spacetime.quality import folded_mask
from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.refine import repair_folds

from meshhelpers import flipped_triangles, near_and_folded, rot_x


def _turned_bar():
    """A bar's frame reconstructed with 16 vertices near its middle turned by 70 degrees: one triangle turned
    past arccos 0.3, none folded (measured)."""
    bar = twist_bar(frames=12, angle=60.0, cross_divisions=4, length_divisions=40)
    V, F = bar.vertices[6], bar.faces
    sys_ = FrameSystem(F, bar.n_vertices, np.concatenate([bar.groups["bottom"], bar.groups["top"]]))
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0), axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:16]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = rot_x(np.radians(70.0))
    U = sys_.solve(V[None], R[None], V[None, sys_.constrained])[0]
    return sys_, V, F, U, R


def _folds(V, F):
    return lambda rows, X: folded_mask(V[None].repeat(len(rows), 0), X, F)


def test_near_rounds_undo_a_nearly_folded_triangle_and_add_no_fold():
    sys_, V, F, U, R = _turned_bar()
    assert near_and_folded(V, U, F) == (1, 0)
    Ur, Rr, left = repair_folds(sys_, V[None], U[None], _folds(V, F), R=R[None], near=True)
    assert near_and_folded(V, Ur[0], F) == (0, 0) and left[0] == 0
    assert flipped_triangles(V, Ur[0], F) == 0
    # handles stay, and the rotations returned reproduce the result (the keyframe propagates without a jump)
    assert np.array_equal(Ur[0, sys_.constrained], U[sys_.constrained])
    again = sys_.solve(V[None], Rr, Ur[:, sys_.constrained])[0]
    assert np.abs(again - Ur[0]).max() < 1e-9 * (1 + np.abs(V).max())


def test_without_near_rounds_the_nearly_folded_triangle_stays():
    # the plain repair has no fold to undo: the frame comes back as it was (so the test above sees the rounds)
    sys_, V, F, U, R = _turned_bar()
    Ur, _, _ = repair_folds(sys_, V[None], U[None], _folds(V, F), R=R[None], near=False)
    assert np.array_equal(Ur[0], U) and near_and_folded(V, Ur[0], F) == (1, 0)


def test_near_rounds_keep_a_round_only_when_it_adds_no_fold():
    # a fold counter that calls every changed frame folded (one triangle): no near round may be kept
    sys_, V, F, U, R = _turned_bar()

    def changed_is_folded(rows, X):
        out = np.zeros((len(rows), F.shape[0]), bool)
        out[:, 0] = [not np.array_equal(x, U) for x in X]
        return out

    Ur, _, left = repair_folds(sys_, V[None], U[None], changed_is_folded, R=R[None], near=True)
    assert np.array_equal(Ur[0], U) and left[0] == 0
