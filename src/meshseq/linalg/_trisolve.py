"""Multi-column solves with an explicit sparse Cholesky factor ``P A P^T = L L^T`` (numba).

CHOLMOD's own solve (and cholespy's) goes column by column through the factor for each block of
right-hand sides; here the right-hand sides are rows of a row-major block, so every nonzero ``l_ij``
of ``L`` updates ``kb`` contiguous numbers at once (``y_i -= l_ij y_j`` over a column block: SIMD, the
block of ``Y`` stays in cache), and the column blocks go to the cores in parallel.  Same arithmetic as
a textbook column-oriented forward / backward substitution; the answer agrees with CHOLMOD's to
round-off (tests/linalg/test_trisolve_numba.py).
"""

from __future__ import annotations

import numpy as np

from ..core.jit import HAVE_NUMBA

__all__ = ["COLUMN_BLOCK", "llt_solve"]

#: right-hand-side columns per block (one block per task; measured on the walker's L_ff: 32 beat 4-16)
COLUMN_BLOCK = 32

if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True, inline="always", fastmath={"contract"})
    def _block(Lp, Li, Lx, perm, B, X, c0, c1):
        """Solve columns ``c0:c1`` of ``B`` into ``X`` (rows of ``B``/``X`` in the original order)."""
        n = B.shape[0]
        w = c1 - c0
        Y = np.empty((n, w))
        for r in range(n):
            src = perm[r]
            for c in range(w):
                Y[r, c] = B[src, c0 + c]
        for j in range(n):  # L y = P b
            d = 1.0 / Lx[Lp[j]]
            for c in range(w):
                Y[j, c] *= d
            for q in range(Lp[j] + 1, Lp[j + 1]):
                i = Li[q]
                lv = Lx[q]
                for c in range(w):
                    Y[i, c] -= lv * Y[j, c]
        acc = np.empty(w)
        for j in range(n - 1, -1, -1):  # L^T x = y
            acc[:] = 0.0
            for q in range(Lp[j] + 1, Lp[j + 1]):
                i = Li[q]
                lv = Lx[q]
                for c in range(w):
                    acc[c] += lv * Y[i, c]
            d = 1.0 / Lx[Lp[j]]
            for c in range(w):
                Y[j, c] = (Y[j, c] - acc[c]) * d
        for r in range(n):
            dst = perm[r]
            for c in range(w):
                X[dst, c0 + c] = Y[r, c]

    @nb.njit(cache=True, parallel=True, nogil=True)
    def _solve_parallel(Lp, Li, Lx, perm, B, X, kb):
        k = B.shape[1]
        for blk in nb.prange((k + kb - 1) // kb):
            c0 = blk * kb
            _block(Lp, Li, Lx, perm, B, X, c0, min(k, c0 + kb))

    @nb.njit(cache=True, nogil=True)
    def _solve_serial(Lp, Li, Lx, perm, B, X, kb):
        k = B.shape[1]
        for c0 in range(0, k, kb):
            _block(Lp, Li, Lx, perm, B, X, c0, min(k, c0 + kb))


def llt_solve(Lp: np.ndarray, Li: np.ndarray, Lx: np.ndarray, perm: np.ndarray, B: np.ndarray,
              kb: int = COLUMN_BLOCK) -> np.ndarray:
    """``X`` with ``A X = B`` for ``P A P^T = L L^T``: ``L`` lower triangular in CSC (``Lp, Li, Lx``, int64 /
    float64, the diagonal first in each column), ``perm`` the rows of ``A`` in factor order
    (``(P b)_r = b[perm[r]]``), ``B (n, k)`` C-contiguous.  Blocks of ``kb`` columns in parallel when
    there are at least two of them."""
    X = np.empty_like(B)
    k = B.shape[1]
    if k < 2 * kb:
        _solve_serial(Lp, Li, Lx, perm, B, X, int(kb))
        return X
    # as many blocks as a multiple of the threads, each at most kb wide: 87 columns on 2 threads are
    # 4 blocks of 22, not 32 + 32 + 23 (one thread idle for a third of the time)
    threads = max(1, nb.get_num_threads())
    blocks = threads * -(-k // (kb * threads))
    _solve_parallel(Lp, Li, Lx, perm, B, X, -(-k // blocks))
    return X
