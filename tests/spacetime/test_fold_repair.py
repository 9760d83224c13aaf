"""Fold repair (issue 9, third pass): each test fails when the repair is removed or reversed.

Folds are counted here from scratch (face normals of the input against the output), not with the
library's counter."""

from pathlib import Path

import numpy as np
import pytest

import meshseq
from meshseq.spec import editor_from_spec, load_spec
from meshseq.spacetime.quality import folded_mask
from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.refine import repair_folds

from meshhelpers import flipped_triangles as _folds, near_and_folded, rot_x as _rot_x
from shared_data import data_path

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "quality"


def _folded_bar(bar):
    """The bar's frame 0 reconstructed with the rotations of a patch turned by 180 degrees (folds there),
    every other rotation the identity, the ends held: the unfolded answer is the rest shape itself."""
    V, F = bar.vertices[0], bar.faces
    con = np.concatenate([bar.groups["bottom"], bar.groups["top"]])
    sys_ = FrameSystem(F, V.shape[0], con)
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0) - [0.0, 0.0, 0.0], axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:6]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = _rot_x(np.pi)
    U = sys_.solve(V[None], R[None], V[None, sys_.constrained])[0]
    return sys_, V, F, U, R


def test_repair_unfolds_a_folded_patch(bar):
    sys_, V, F, U, R0 = _folded_bar(bar)
    before = _folds(V, U, F)
    assert before > 0
    Ur, R, left = repair_folds(sys_, V[None], U[None], lambda rows, X: folded_mask(V[None].repeat(len(rows), 0), X, F),
                               R=R0[None])
    assert _folds(V, Ur[0], F) == 0 == left[0]
    # closer to the rest shape, the fold-free answer, than the folded input was (independent distance)
    assert np.abs(Ur[0] - V).max() < 0.5 * np.abs(U - V).max()
    # the constrained vertices stay put, and the returned rotations reproduce the result
    assert np.array_equal(Ur[0, sys_.constrained], U[sys_.constrained])
    again = sys_.solve(V[None], R, Ur[:, sys_.constrained])[0]
    assert np.abs(again - Ur[0]).max() < 1e-9 * (1 + np.abs(V).max())


def test_repair_leaves_a_fold_free_frame_alone(bar):
    sys_, V, F, _, _ = _folded_bar(bar)
    U = bar.vertices[3]  # twisted, no fold against itself
    Ur, _, left = repair_folds(sys_, U[None], U[None], lambda rows, X: folded_mask(U[None], X, F))
    assert left[0] == 0 and np.array_equal(Ur[0], U)


@pytest.mark.realdata
def test_crane_keyframe_60_has_no_fold_with_the_default_solve():
    # measured: the default keyframe solve (linear start, 10 ALS iterations) folds 21 triangles at the
    # wrist of the raised hand (none of them flips in the input within 2 frames); with the repair 0
    seq = meshseq.load(data_path("crane", "crane.pc2"))
    ed = editor_from_spec(seq, load_spec(EXAMPLES / "crane_hand_raise.json"))
    U = ed.solve_keyframe(60, init="method")  # a keyframe solve only: no propagation
    assert _folds(seq.vertices[60], U, seq.faces) == 0
    # and the near folds (turned 72.5 - 90 degrees: in-between frames tip them over) are undone but a few
    # (measured: 42 without the keyframe repair's near rounds, 5 with them)
    assert near_and_folded(seq.vertices[60], U, seq.faces)[0] <= 10
