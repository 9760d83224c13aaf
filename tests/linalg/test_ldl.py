"""meshseq.linalg._ldl: numeric L D L^T of many matrices of one pattern (parallel), against scipy's spsolve."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

pytest.importorskip("numba")

from meshseq.linalg import _ldl  # noqa: E402
from meshseq.linalg._ldl import SymbolicLDL, fill_reducing_order  # noqa: E402


def grid_laplacians(rng, m=14, count=4, shift=1e-2):
    """``count`` weighted graph Laplacians of an ``m x m`` grid with diagonals (one pattern, random weights),
    made definite by a small diagonal shift; CSC with sorted indices."""
    idx = np.arange(m * m).reshape(m, m)
    e = np.concatenate([np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()], np.c_[idx[:-1].ravel(), idx[1:].ravel()],
                        np.c_[idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()]])
    out = []
    for _ in range(count):
        w = rng.uniform(0.1, 2.0, size=len(e))
        W = sp.coo_matrix((np.r_[w, w], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(m * m, m * m))
        A = (sp.diags(np.asarray(W.sum(axis=1)).ravel() + shift) - W).tocsc()
        A.sort_indices()
        out.append(A)
    return out


@pytest.mark.parametrize("k", [1, 3, 5])
def test_batch_factors_solve_like_spsolve(rng, k):
    mats = grid_laplacians(rng)
    S = SymbolicLDL(mats[0])
    LX, DX, bad = S.factor(np.stack([A.data for A in mats]))
    assert (bad == -1).all()
    B = rng.normal(size=(mats[0].shape[0], k))
    for j, A in enumerate(mats):
        ref = spla.spsolve(A, B).reshape(B.shape)
        got = S.solve(LX[j], DX[j], B)
        assert np.abs(got - ref).max() <= 1e-10 * np.abs(ref).max()
    assert S.solve(LX[1], DX[1], B[:, 0]).shape == (B.shape[0],)
    # several right-hand sides, each with its own factor, in parallel
    which = np.array([3, 0, 0, 2])
    BS = rng.normal(size=(4, B.shape[0], k))
    XS = S.solve_batch(LX, DX, which, BS)
    for j, f in enumerate(which):
        assert np.abs(mats[f] @ XS[j] - BS[j]).max() <= 1e-10 * np.abs(BS[j]).max()


def test_batch_equals_one_by_one(rng):
    """Factoring in a parallel batch gives the same numbers as one matrix at a time (no shared scratch)."""
    mats = grid_laplacians(rng, count=5)
    S = SymbolicLDL(mats[0])
    data = np.stack([A.data for A in mats])
    LX, DX, _ = S.factor(data)
    for j in range(5):
        L1, D1, _ = S.factor(data[j : j + 1])
        assert np.array_equal(L1[0], LX[j]) and np.array_equal(D1[0], DX[j])


def test_a_matrix_that_is_not_positive_definite_is_flagged(rng):
    mats = grid_laplacians(rng, count=2)
    bad_data = mats[1].data.copy()
    bad_data[np.flatnonzero(mats[1].indices == 7)] *= -1.0  # column 7 with a negative diagonal (and flipped edges)
    S = SymbolicLDL(mats[0])
    _, _, bad = S.factor(np.stack([mats[0].data, bad_data]))
    assert bad[0] == -1 and bad[1] >= 0


@pytest.mark.parametrize("source", ["default", "scipy"])
def test_the_ordering_reduces_fill(rng, monkeypatch, source):
    """Both ordering sources (CHOLMOD when installed, else SuperLU's minimum degree) give a permutation whose
    factor has far fewer nonzeros than a random order's; the factors still solve exactly."""
    if source == "scipy":
        monkeypatch.setitem(sys.modules, "sksparse.cholmod", None)  # import fails: the scipy branch
    A = grid_laplacians(rng, m=30, count=1)[0]
    perm = fill_reducing_order(A)
    assert np.array_equal(np.sort(perm), np.arange(A.shape[0]))
    good = SymbolicLDL(A, perm=perm)
    rand = SymbolicLDL(A, perm=rng.permutation(A.shape[0]))
    assert good.nnz_L < 0.5 * rand.nnz_L
    LX, DX, _ = good.factor(A.data[None])
    b = rng.normal(size=A.shape[0])
    assert np.abs(A @ good.solve(LX[0], DX[0], b) - b).max() <= 1e-10 * np.abs(b).max()


def test_bad_arguments():
    with pytest.raises(Exception, match="square"):
        SymbolicLDL(sp.csc_matrix(np.ones((2, 3))))
    assert _ldl.HAVE_NUMBA


def test_a_singular_matrix_is_flagged(rng):
    """A Laplacian without the shift is singular (constant null space): its last pivot is round-off against the
    diagonal, flagged although it may come out positive."""
    A = grid_laplacians(rng, count=1, shift=0.0)[0]
    S = SymbolicLDL(A)
    _, _, bad = S.factor(A.data[None])
    assert bad[0] >= 0
