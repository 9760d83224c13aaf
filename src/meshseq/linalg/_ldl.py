"""Numeric ``L D L^T`` factorizations of many matrices of one sparsity pattern, on every core (numba).

The cotan systems of a sequence (one per frame) share their pattern, so one symbolic analysis
(fill-reducing ordering, elimination tree, column counts of ``L``) serves all of them and only the
numbers are recomputed per matrix.  CHOLMOD can do the same (``cholesky_inplace``), but it holds the
GIL, so its numeric refactorizations run one at a time on one core; here a batch of matrices is
factored in a ``prange`` (one matrix per task, no GIL), and the factors solve their right-hand sides
with the same kernels.

The algorithm is the textbook up-looking (row by row) sparse ``L D L^T``: row ``k`` of ``L`` is a
sparse triangular solve with the rows above it, its pattern the reach of column ``k``'s entries in the
elimination tree.  ``L`` is unit lower triangular in CSC without its diagonal (``Lp, Li, Lx``),
``D`` the pivots; the matrix is ``P A P^T = L D L^T`` with ``(P b)_r = b[perm[r]]``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.errors import UsageError
from ..core.jit import HAVE_NUMBA

__all__ = ["SymbolicLDL", "fill_reducing_order", "PIVOT_FLOOR"]

#: a pivot ``d_k`` at most this fraction of its diagonal entry ``A_kk`` means a singular matrix (``d_k / A_kk``
#: is at least ``1 / cond(A)``; see :data:`meshseq.linalg.cholesky.SINGULAR_CONDITION`)
PIVOT_FLOOR = 1e-13


def fill_reducing_order(A) -> np.ndarray:
    """A fill-reducing ordering of the symmetric matrix ``A``: ``perm`` with ``P A P^T`` the matrix reordered
    (row ``r`` of the reordered matrix is row ``perm[r]`` of ``A``).  CHOLMOD's (AMD / METIS, its own choice)
    when scikit-sparse imports, else SuperLU's multiple minimum degree on ``A + A^T`` (scipy)."""
    A = sp.csc_matrix(A, dtype=np.float64)
    try:
        from sksparse.cholmod import analyze

        return np.asarray(analyze(A, mode="simplicial").P(), np.int64)
    except Exception:  # ImportError, or a broken shared library
        pass
    import scipy.sparse.linalg as spla

    # SuperLU orders columns by minimum degree on the pattern of A + A^T; with the diagonal as pivot
    # (threshold 0) and symmetric mode its row order is the same, so perm_c is a symmetric ordering
    lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return np.argsort(np.asarray(lu.perm_c, np.int64))


if HAVE_NUMBA:  # numba kernels (the callers check use_numba(); without numba the class cannot be used)
    import numba as nb

    @nb.njit(cache=True)
    def _etree_counts(n, Up, Ui):
        """Elimination tree and column counts (off-diagonal) of ``L`` for the upper triangle ``(Up, Ui)``
        of the reordered matrix (CSC: column ``k`` holds rows ``i <= k``)."""
        parent = np.full(n, -1, np.int64)
        flag = np.empty(n, np.int64)
        cnt = np.zeros(n, np.int64)
        for k in range(n):
            flag[k] = k
            for p in range(Up[k], Up[k + 1]):
                i = Ui[p]
                while i < k and flag[i] != k:
                    if parent[i] == -1:
                        parent[i] = k
                    cnt[i] += 1
                    flag[i] = k
                    i = parent[i]
        return parent, cnt

    @nb.njit(cache=True, inline="always")
    def _factor_one(n, Up, Ui, Ux, parent, Lp, Li, Lx, D, y, flag, pattern, nz, write):
        """Up-looking ``L D L^T`` of one matrix into ``Li, Lx, D``; returns the first column with a pivot
        that is not positive (``-1``: none)."""
        for k in range(n):
            y[k] = 0.0
            top = n
            flag[k] = k
            nz[k] = 0
            for p in range(Up[k], Up[k + 1]):
                i = Ui[p]
                y[i] += Ux[p]
                ln = 0
                while flag[i] != k:
                    pattern[ln] = i
                    ln += 1
                    flag[i] = k
                    i = parent[i]
                while ln > 0:
                    top -= 1
                    ln -= 1
                    pattern[top] = pattern[ln]
            d = y[k]
            y[k] = 0.0
            for t in range(top, n):
                i = pattern[t]
                yi = y[i]
                y[i] = 0.0
                p2 = Lp[i] + nz[i]
                for p in range(Lp[i], p2):
                    y[Li[p]] -= Lx[p] * yi
                lki = yi / D[i]
                d -= lki * yi
                if write:
                    Li[p2] = k
                Lx[p2] = lki
                nz[i] += 1
            # a pivot that is not positive, or round-off small against its diagonal (a part of the matrix's graph
            # with no constraint: singular), stops the factorization
            if not d > PIVOT_FLOOR * Ux[Up[k + 1] - 1]:
                return k
            D[k] = d
        return -1

    @nb.njit(cache=True, parallel=True, nogil=True)
    def _factor_batch(n, Up, Ui, UX, parent, Lp, Li, LX, DX, bad):
        """Factor the matrices ``UX[m]`` (values on the pattern ``Up, Ui``) into ``LX[m], DX[m]``, in parallel."""
        for m in nb.prange(UX.shape[0]):
            y = np.zeros(n)
            flag = np.empty(n, np.int64)
            pattern = np.empty(n, np.int64)
            nz = np.empty(n, np.int64)
            bad[m] = _factor_one(n, Up, Ui, UX[m], parent, Lp, Li, LX[m], DX[m], y, flag, pattern, nz, False)

    @nb.njit(cache=True)
    def _pattern_of_L(n, Up, Ui, parent, Lp, Li):
        """The row indices ``Li`` of ``L`` (structural: a factorization of a diagonally dominant matrix of the pattern)."""
        Ux = np.full(Ui.size, -1.0)
        for k in range(n):
            Ux[Up[k + 1] - 1] = float(n + 1)  # the diagonal ends each column of the upper triangle
        _factor_one(n, Up, Ui, Ux, parent, Lp, Li, np.empty(Li.size), np.empty(n), np.zeros(n),
                    np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64), True)

    @nb.njit(cache=True, inline="always")
    def _solve_one(Lp, Li, Lx, D, perm, B, X):
        """``X = A^-1 B`` for ``P A P^T = L D L^T``, ``B, X (n, w)`` (row-major; all columns at once)."""
        n, w = B.shape
        if w == 3:  # the common case (one frame's x, y, z): the three columns in registers
            Y3 = np.empty((n, 3))
            for r in range(n):
                s = perm[r]
                Y3[r, 0] = B[s, 0]
                Y3[r, 1] = B[s, 1]
                Y3[r, 2] = B[s, 2]
            for j in range(n):
                y0, y1, y2 = Y3[j, 0], Y3[j, 1], Y3[j, 2]
                for p in range(Lp[j], Lp[j + 1]):
                    i = Li[p]
                    lv = Lx[p]
                    Y3[i, 0] -= lv * y0
                    Y3[i, 1] -= lv * y1
                    Y3[i, 2] -= lv * y2
                d = 1.0 / D[j]
                Y3[j, 0] = y0 * d
                Y3[j, 1] = y1 * d
                Y3[j, 2] = y2 * d
            for j in range(n - 1, -1, -1):
                y0, y1, y2 = Y3[j, 0], Y3[j, 1], Y3[j, 2]
                for p in range(Lp[j], Lp[j + 1]):
                    i = Li[p]
                    lv = Lx[p]
                    y0 -= lv * Y3[i, 0]
                    y1 -= lv * Y3[i, 1]
                    y2 -= lv * Y3[i, 2]
                Y3[j, 0] = y0
                Y3[j, 1] = y1
                Y3[j, 2] = y2
                s = perm[j]
                X[s, 0] = y0
                X[s, 1] = y1
                X[s, 2] = y2
            return
        Y = np.empty((n, w))
        for r in range(n):
            for c in range(w):
                Y[r, c] = B[perm[r], c]
        for j in range(n):
            for p in range(Lp[j], Lp[j + 1]):
                i = Li[p]
                lv = Lx[p]
                for c in range(w):
                    Y[i, c] -= lv * Y[j, c]
            d = 1.0 / D[j]
            for c in range(w):
                Y[j, c] *= d
        for j in range(n - 1, -1, -1):
            for p in range(Lp[j], Lp[j + 1]):
                i = Li[p]
                lv = Lx[p]
                for c in range(w):
                    Y[j, c] -= lv * Y[i, c]
        for r in range(n):
            for c in range(w):
                X[perm[r], c] = Y[r, c]

    @nb.njit(cache=True, nogil=True)
    def _solve(Lp, Li, Lx, D, perm, B, X):
        _solve_one(Lp, Li, Lx, D, perm, B, X)

    @nb.njit(cache=True, parallel=True, nogil=True)
    def _solve_batch(Lp, Li, LX, DX, which, perm, BS, XS):
        """``XS[m] = A_{which[m]}^-1 BS[m]`` for every ``m``, in parallel."""
        for m in nb.prange(BS.shape[0]):
            f = which[m]
            _solve_one(Lp, Li, LX[f], DX[f], perm, BS[m], XS[m])


class SymbolicLDL:
    """The symbolic analysis of a symmetric positive-definite pattern, shared by the numeric factors of many matrices.

    Parameters
    ----------
    A : (n, n) sparse matrix
        A matrix of the pattern (its values choose nothing but CHOLMOD's ordering heuristic).
    perm : (n,) int, optional
        The fill-reducing ordering (default :func:`fill_reducing_order`).

    Attributes
    ----------
    n : int
    perm : (n,) int64
    nnz_L : int
        Off-diagonal nonzeros of ``L``.
    """

    def __init__(self, A, perm: np.ndarray | None = None):
        if not HAVE_NUMBA:
            raise UsageError("SymbolicLDL needs numba (pip install 'meshseq[fast]')")
        A = sp.csc_matrix(A, dtype=np.float64)
        if A.shape[0] != A.shape[1]:
            raise UsageError(f"A: expected a square matrix, got shape {A.shape}")
        n = self.n = A.shape[0]
        A.sort_indices()
        self.indptr, self.indices = A.indptr.copy(), A.indices.copy()
        self.perm = np.asarray(fill_reducing_order(A) if perm is None else perm, np.int64)
        inv = np.empty(n, np.int64)
        inv[self.perm] = np.arange(n)
        # the upper triangle of P A P^T as CSC, and for each of its entries the entry of A's data it takes
        col = np.repeat(np.arange(n), np.diff(A.indptr))
        r, c = inv[A.indices], inv[col]
        keep = r <= c
        src = np.flatnonzero(keep)
        order = np.lexsort((r[keep], c[keep]))
        self._src = src[order]
        rows, cols = r[keep][order], c[keep][order]
        self.Up = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(cols, minlength=n), out=self.Up[1:])
        self.Ui = rows.astype(np.int64)
        self.parent, cnt = _etree_counts(n, self.Up, self.Ui)
        self.Lp = np.zeros(n + 1, np.int64)
        np.cumsum(cnt, out=self.Lp[1:])
        self.nnz_L = int(self.Lp[-1])
        self.Li = np.empty(self.nnz_L, np.int32)  # int32: a solve streams L, half the index bytes
        _pattern_of_L(n, self.Up, self.Ui, self.parent, self.Lp, self.Li)

    def upper_values(self, data: np.ndarray) -> np.ndarray:
        """The values of the reordered upper triangle from CSC data arrays of ``A``'s pattern, ``(..., nnz_A)``."""
        return np.ascontiguousarray(np.asarray(data, np.float64)[..., self._src])

    def factor(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numeric factors of the matrices with CSC data ``data (m, nnz_A)`` on this pattern, in parallel.

        Returns ``(Lx (m, nnz_L), D (m, n), bad (m,))``: ``bad[j] >= 0`` is the first pivot of matrix ``j``
        that is not positive or below :data:`PIVOT_FLOOR` of its diagonal entry (the matrix is not positive
        definite, or singular; its factor is garbage), else ``-1``."""
        UX = self.upper_values(np.atleast_2d(data))
        m = UX.shape[0]
        LX = np.empty((m, self.nnz_L))
        DX = np.empty((m, self.n))
        bad = np.empty(m, np.int64)
        if m:
            _factor_batch(self.n, self.Up, self.Ui, UX, self.parent, self.Lp, self.Li, LX, DX, bad)
        return LX, DX, bad

    def solve(self, Lx: np.ndarray, D: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``A^-1 B`` with one numeric factor ``(Lx, D)``; ``B (n,)`` or ``(n, k)``."""
        B = np.asarray(B, np.float64)
        B2 = np.ascontiguousarray(B.reshape(self.n, -1))
        X = np.empty_like(B2)
        _solve(self.Lp, self.Li, Lx, D, self.perm, B2, X)
        return X.reshape(B.shape)

    def solve_batch(self, LX: np.ndarray, DX: np.ndarray, which: np.ndarray, BS: np.ndarray) -> np.ndarray:
        """``XS[j] = A_{which[j]}^-1 BS[j]`` for ``BS (m, n, k)``, the factors ``LX, DX`` stacked, in parallel."""
        BS = np.ascontiguousarray(BS, np.float64)
        XS = np.empty_like(BS)
        if BS.shape[0]:
            _solve_batch(self.Lp, self.Li, LX, DX, np.asarray(which, np.int64), self.perm, BS, XS)
        return XS
