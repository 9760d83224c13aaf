"""The numba multi-column solve with an explicit Cholesky factor (linalg._trisolve) against scipy's own
LU solve of the same matrix: every column count around the block size, serial and parallel paths."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from meshhelpers import icosphere
from meshseq.core.jit import HAVE_NUMBA
from meshseq.geometry import laplacian
from meshseq.linalg import CholeskyFactor, available_backends
from meshseq.linalg import cholesky as chol
from meshseq.linalg._trisolve import COLUMN_BLOCK, llt_solve

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")


def _system():
    V, F = icosphere(3)
    L = laplacian(V, F, "cotan").tocsr()
    free = np.arange(40, len(V))  # 40 vertices held: L_ff is positive definite
    return L[free][:, free].tocsc()


def _dense_factor(A, rng):
    """An independent L L^T of P A P^T: numpy's dense Cholesky under a random permutation."""
    perm = rng.permutation(A.shape[0])
    Ld = np.linalg.cholesky(A.toarray()[np.ix_(perm, perm)])
    L = sp.csc_matrix(np.where(np.abs(Ld) > 0, Ld, 0.0))
    L.sort_indices()
    return L.indptr.astype(np.int64), L.indices.astype(np.int64), L.data.copy(), perm.astype(np.int64)


@pytest.mark.parametrize("k", [1, 3, COLUMN_BLOCK - 1, 2 * COLUMN_BLOCK, 2 * COLUMN_BLOCK + 5])
def test_llt_solve_matches_splu(k, rng):
    A = _system()
    B = np.ascontiguousarray(rng.normal(size=(A.shape[0], k)))
    X = llt_solve(*_dense_factor(A, rng), B)
    ref = spla.splu(A).solve(B)
    assert np.abs(X - ref).max() <= 1e-10 * np.abs(ref).max()


@pytest.mark.skipif("cholmod" not in available_backends(), reason="CHOLMOD (scikit-sparse) not installed")
def test_cholmod_wide_solve_and_refactor(rng):
    A = _system()
    B = rng.normal(size=(A.shape[0], 3 * COLUMN_BLOCK))
    f = CholeskyFactor(A, backend="cholmod", cholmod_mode="simplicial")
    assert B.shape[1] >= chol.NUMBA_SOLVE_COLUMNS
    for M in (A, (A + sp.diags(np.linspace(0.1, 2.0, A.shape[0]))).tocsc()):  # then a numeric refactor
        f = f.refactor(M) if M is not A else f
        X = f.solve(B)
        ref = spla.splu(M).solve(B)
        assert np.abs(X - ref).max() <= 1e-10 * np.abs(ref).max()
        narrow = f.solve(B[:, :3])  # CHOLMOD's own solve
        assert np.abs(narrow - X[:, :3]).max() <= 1e-10 * np.abs(ref).max()
