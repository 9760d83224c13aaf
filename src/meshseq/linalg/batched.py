"""Many sparse Cholesky factorizations of one sparsity pattern at once (numba): the cotan systems of a chunk.

With cotan weights every frame has its own matrix ``A_t`` but all of them share one pattern (the free
block of the Laplacian of one connectivity).  One symbolic analysis (CHOLMOD's fill-reducing ordering
and the pattern of its factor) then serves every frame, and the numbers of ``B`` frames are factored
*together*: the factors are stored interleaved, ``Lx[q, b]`` for entry ``q`` of the shared pattern and
frame ``b``, so every index of the left-looking column algorithm (which column updates which, where an
entry lands) is looked up once for ``B`` frames and the arithmetic runs on ``B`` contiguous numbers
(SIMD), instead of once per frame and number as in a frame-by-frame numeric refactorization.  Batches
of frames go to the cores in parallel.  The triangular solves are batched the same way (each frame
solved with its own factor, the right-hand sides of a batch interleaved).

The arithmetic is that of a textbook left-looking ``L L^T`` factorization: the result is each frame's
exact Cholesky factor, to round-off (tests/linalg/test_batched_cholesky.py checks the solutions against
scipy's ``spsolve`` of every frame's own matrix).

Measured on the elephant gallop's cotan systems (40k free vertices, nnz(L) 1.2 M): see
docs/benchmarks.md, "Cotan weights".
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.errors import ConstraintError, UsageError
from ..core.jit import HAVE_NUMBA

__all__ = ["BatchedCholesky", "FRAME_BLOCK", "available"]

#: frames factored together in one interleaved block (8 doubles: one cache line, one AVX-512 register)
FRAME_BLOCK = 8


def available() -> bool:
    """Whether :class:`BatchedCholesky` can run here: numba for the kernels and CHOLMOD for the symbolic analysis."""
    if not HAVE_NUMBA:
        return False
    try:
        import sksparse.cholmod  # noqa: F401
    except Exception:  # ImportError, or a broken shared library
        return False
    return True


if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True, nogil=True, fastmath={"contract"})
    def _factor_block(Lp, Li, Rp, Rk, Rq, Lx, pos):
        """Left-looking ``L L^T`` of the interleaved block ``Lx (nnz, B)`` in place (``Lx`` holds the lower
        triangle of ``P A P^T`` of every frame on the factor's pattern, zeros at fill).  Returns -1, or the
        first column whose pivot is not positive."""
        n = Lp.size - 1
        B = Lx.shape[1]
        bad = -1
        for j in range(n):
            for q in range(Lp[j], Lp[j + 1]):
                pos[Li[q]] = q
            for t in range(Rp[j], Rp[j + 1]):  # every column k < j with l_jk != 0
                k = Rk[t]
                qj = Rq[t]
                for q in range(qj, Lp[k + 1]):  # rows >= j of column k: all in column j's pattern
                    p = pos[Li[q]]
                    for b in range(B):
                        Lx[p, b] -= Lx[qj, b] * Lx[q, b]
            p0 = Lp[j]
            for b in range(B):
                d = Lx[p0, b]
                if not d > 0.0:
                    if bad < 0:
                        bad = j
                    d = 1.0
                Lx[p0, b] = np.sqrt(d)
            for q in range(p0 + 1, Lp[j + 1]):
                for b in range(B):
                    Lx[q, b] /= Lx[p0, b]
        return bad

    @nb.njit(cache=True, nogil=True, fastmath={"contract"})
    def _factor_block_sn(Lp, Li, Rp, Rk, Rq, Sp, Lx, loc, mark):
        """:func:`_factor_block` by supernodes ``Sp`` (runs of columns whose patterns nest: column ``j + 1``'s
        is column ``j``'s without ``j``).  A column ``k`` left of a supernode is read once for all the
        supernode's columns it updates (its segment stays in cache), and the updates inside a supernode
        are dense (no index lookups): the same arithmetic as the column-by-column loop, in another order."""
        B = Lx.shape[1]
        bad = -1
        for s in range(Sp.size - 1):
            s0, s1 = Sp[s], Sp[s + 1]
            base = Lp[s0]
            for q in range(base, Lp[s0 + 1]):
                loc[Li[q]] = q - base  # local row number in the supernode's first column
            for j in range(s0, s1):  # columns k left of the supernode, each once
                for t in range(Rp[j], Rp[j + 1]):
                    k = Rk[t]
                    if k >= s0 or mark[k] == s:
                        continue
                    mark[k] = s
                    end = Lp[k + 1]
                    q1 = Rq[t]  # row j, the first row of column k in the supernode
                    while q1 < end and Li[q1] < s1:
                        i = Li[q1]  # the target column
                        off = Lp[i] - (i - s0)  # entry of local row r in column i: off + r
                        for q2 in range(q1, end):
                            p = off + loc[Li[q2]]
                            for b in range(B):
                                Lx[p, b] -= Lx[q1, b] * Lx[q2, b]
                        q1 += 1
            for j in range(s0, s1):  # inside the supernode: dense, column j's rows are local rows j - s0 ...
                pj = Lp[j]
                cnt = Lp[j + 1] - pj
                for k in range(s0, j):
                    pk = Lp[k] + (j - k)  # row j of column k; rows below follow in the same order
                    for r in range(cnt):
                        for b in range(B):
                            Lx[pj + r, b] -= Lx[pk, b] * Lx[pk + r, b]
                for b in range(B):
                    d = Lx[pj, b]
                    if not d > 0.0:
                        if bad < 0:
                            bad = j
                        d = 1.0
                    Lx[pj, b] = np.sqrt(d)
                for r in range(1, cnt):
                    for b in range(B):
                        Lx[pj + r, b] /= Lx[pj, b]
        return bad

    @nb.njit(cache=True, parallel=True, nogil=True)
    def _factor_blocks(Lp, Li, Rp, Rk, Rq, Sp, Lx3):
        nblk = Lx3.shape[0]
        n = Lp.size - 1
        bad = np.full(nblk, -1, np.int64)
        for i in nb.prange(nblk):
            if Sp.size > 0:
                bad[i] = _factor_block_sn(Lp, Li, Rp, Rk, Rq, Sp, Lx3[i], np.empty(n, np.int64),
                                          np.full(n, -1, np.int64))
            else:
                bad[i] = _factor_block(Lp, Li, Rp, Rk, Rq, Lx3[i], np.empty(n, np.int64))
        return bad

    @nb.njit(cache=True, nogil=True, fastmath={"contract"})
    def _solve_block(Lp, Li, Lx, perm, Bm, X):
        """``X[:, :, b] = A_b^{-1} Bm[:, :, b]`` for the frames ``b`` of one block: ``Lx (nnz, B)``,
        ``Bm, X (n, C, B)`` (frames innermost, as in ``Lx``: the inner loops run over ``B`` contiguous numbers)."""
        n = Lp.size - 1
        C, B = Bm.shape[1], Bm.shape[2]
        Y = np.empty((n, C, B))
        for r in range(n):
            src = perm[r]
            for c in range(C):
                for b in range(B):
                    Y[r, c, b] = Bm[src, c, b]
        dinv = np.empty(B)
        for j in range(n):  # L y = P b
            p0 = Lp[j]
            for b in range(B):
                dinv[b] = 1.0 / Lx[p0, b]
            for c in range(C):
                for b in range(B):
                    Y[j, c, b] *= dinv[b]
            for q in range(p0 + 1, Lp[j + 1]):
                i = Li[q]
                for c in range(C):
                    for b in range(B):
                        Y[i, c, b] -= Lx[q, b] * Y[j, c, b]
        acc = np.empty((C, B))
        for j in range(n - 1, -1, -1):  # L^T x = y
            acc[:, :] = 0.0
            p0 = Lp[j]
            for q in range(p0 + 1, Lp[j + 1]):
                i = Li[q]
                for c in range(C):
                    for b in range(B):
                        acc[c, b] += Lx[q, b] * Y[i, c, b]
            for c in range(C):
                for b in range(B):
                    Y[j, c, b] = (Y[j, c, b] - acc[c, b]) / Lx[p0, b]
        for r in range(n):
            dst = perm[r]
            for c in range(C):
                for b in range(B):
                    X[dst, c, b] = Y[r, c, b]

    @nb.njit(cache=True, parallel=True, nogil=True)
    def _solve_blocks(Lp, Li, Lx3, perm, Bm4, X4):
        for i in nb.prange(Lx3.shape[0]):
            _solve_block(Lp, Li, Lx3[i], perm, Bm4[i], X4[i])

    @nb.njit(cache=True, nogil=True)
    def _solve_one(Lp, Li, Lx3, perm, Bm4, X4):
        _solve_block(Lp, Li, Lx3[0], perm, Bm4[0], X4[0])

    @nb.njit(cache=True, nogil=True)
    def _factor_one(Lp, Li, Rp, Rk, Rq, Sp, Lx3):
        n = Lp.size - 1
        bad = np.full(1, -1, np.int64)
        bad[0] = _factor_block_sn(Lp, Li, Rp, Rk, Rq, Sp, Lx3[0], np.empty(n, np.int64), np.full(n, -1, np.int64))
        return bad

    @nb.njit(cache=True, nogil=True)
    def _gather_nb(Lx3, sblk, slane, out):
        B = out.shape[2]
        nnz = Lx3.shape[1]
        for ob in range(out.shape[0]):
            for q in range(nnz):
                for b in range(B):
                    i = ob * B + b
                    out[ob, q, b] = Lx3[sblk[i], q, slane[i]]

    @nb.njit(cache=True, nogil=True)
    def _scatter_values(amap, src, data, Lx3, B):
        """``Lx3[blk, amap[e], b] = data[blk * B + b, src[e]]`` (zeros elsewhere) for the frames of ``data (T, nnzA)``."""
        Lx3[:, :, :] = 0.0
        T = data.shape[0]
        for t in range(T):
            blk, b = t // B, t % B
            for e in range(amap.size):
                Lx3[blk, amap[e], b] = data[t, src[e]]


def _gather_lanes(Lx3, sblk, slane, out):
    """``out[i // B, :, i % B] = Lx3[sblk[i], :, slane[i]]`` (numba when it runs: a strided copy otherwise)."""
    if HAVE_NUMBA:
        _gather_nb(Lx3, sblk, slane, out)
    else:
        B = out.shape[2]
        for i in range(sblk.size):
            out[i // B, :, i % B] = Lx3[sblk[i], :, slane[i]]


class BatchedCholesky:
    """The pattern of one sparse SPD matrix, analysed once; factor and solve many matrices of that pattern.

    Parameters
    ----------
    template : (n, n) sparse matrix
        Symmetric positive definite; every matrix given to :meth:`factor` has its pattern (its CSC
        ``indptr`` / ``indices``, entries in that order).

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> A = sp.csc_matrix(np.array([[4.0, 1, 0], [1, 3, 1], [0, 1, 2]]))
    >>> bc = BatchedCholesky(A)                                 # doctest: +SKIP
    >>> f = bc.factor(np.stack([A.data, 2 * A.data]))          # two matrices: A and 2A  # doctest: +SKIP
    >>> X = f.solve(np.ones((2, 3, 1)))                         # doctest: +SKIP
    >>> bool(np.allclose(X[1], X[0] / 2))                       # doctest: +SKIP
    True
    """

    def __init__(self, template, supernodes: bool = True):
        if not available():
            raise UsageError("BatchedCholesky: needs numba and scikit-sparse (CHOLMOD) installed")
        from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky

        A = sp.csc_matrix(template, dtype=np.float64)
        A.sort_indices()
        n = self.n = A.shape[0]
        self.nnz_a = A.nnz
        self._indptr, self._indices = A.indptr.copy(), A.indices.copy()
        try:
            f = cholesky(A, mode="simplicial")  # the symbolic analysis (and one numeric factor, for its pattern)
        except CholmodNotPositiveDefiniteError as e:
            raise ConstraintError(
                "the system is singular: some part of the mesh has no constraint (add a handle on it)") from e
        L = f.L().tocsc()
        L.sort_indices()
        self.perm = np.asarray(f.P(), np.int64)  # (P b)_r = b[perm[r]]
        iperm = np.empty(n, np.int64)
        iperm[self.perm] = np.arange(n)
        self.Lp, self.Li = L.indptr.astype(np.int64), L.indices.astype(np.int64)
        self.nnz = int(self.Li.size)
        # rows of the strictly lower part: for row j, the columns k < j with l_jk != 0 and where l_jk sits
        qs = np.arange(self.nnz, dtype=np.int64)
        cols = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.Lp))
        low = self.Li != cols
        R = sp.csr_matrix((qs[low] + 1, (self.Li[low], cols[low])), shape=(n, n))
        R.sort_indices()
        self.Rp, self.Rk = R.indptr.astype(np.int64), R.indices.astype(np.int64)
        self.Rq = (R.data - 1).astype(np.int64)
        # where every entry of A's lower triangle (permuted) goes in the factor's pattern
        arow = iperm[A.indices]
        acol = iperm[np.repeat(np.arange(n, dtype=np.int64), np.diff(A.indptr))]
        lower = arow >= acol
        r, c = arow[lower], acol[lower]
        ukey = cols * n + self.Li  # sorted: columns ascending, rows ascending within
        key = c * n + r
        at = np.searchsorted(ukey, key)
        if np.any(at >= ukey.size) or np.any(ukey[np.minimum(at, ukey.size - 1)] != key):
            raise UsageError("BatchedCholesky: the factor's pattern does not cover the matrix (internal error)")
        # supernodes: column j + 1 continues column j's when its pattern is column j's without j
        cnt = np.diff(self.Lp)
        nxt = np.zeros(n, bool)
        if n > 1:
            second = np.where(cnt[:-1] > 1, self.Li[np.minimum(self.Lp[:-2] + 1, self.nnz - 1)], -1)
            nxt[:-1] = (second == np.arange(1, n)) & (cnt[:-1] == cnt[1:] + 1)
        starts = np.flatnonzero(np.concatenate([[True], ~nxt[:-1]])) if n else np.zeros(0, np.int64)
        self.Sp = np.concatenate([starts, [n]]).astype(np.int64) if supernodes else np.zeros(0, np.int64)
        self._amap = at.astype(np.int64)
        self._asrc = np.flatnonzero(lower).astype(np.int64)
        #: frames factored so far
        self.n_factorizations = 0

    def blocks(self, T: int) -> int:
        """Frames per interleaved block for ``T`` frames: at most :data:`FRAME_BLOCK`, as many blocks as a
        multiple of the threads (10 frames on 2 threads: 2 blocks of 5, not 8 + 2)."""
        threads = max(1, nb.get_num_threads())
        nblk = threads * -(-T // (FRAME_BLOCK * threads))
        return max(1, -(-T // nblk))

    def factor(self, data: np.ndarray) -> "BatchedFactor":
        """Factor the matrices whose CSC data (on the template's pattern) are the rows of ``data (T, nnz_a)``."""
        data = np.ascontiguousarray(data, dtype=np.float64)
        if data.ndim != 2 or data.shape[1] != self.nnz_a:
            raise UsageError(f"data: expected shape (frames, {self.nnz_a}), got {data.shape}")
        T = data.shape[0]
        B = self.blocks(T)
        nblk = -(-T // B)
        Lx3 = np.empty((nblk, self.nnz, B))
        _scatter_values(self._amap, self._asrc, data, Lx3, B)
        if T < nblk * B:  # pad the last block with copies of its first frame (factored, never used)
            last = (nblk - 1) * B
            Lx3[-1, :, T - last:] = Lx3[-1, :, :1]
        # one block: the serial kernel (no thread hand-off; with supernodes, as every block by default)
        one = nblk == 1 and self.Sp.size > 0
        bad = (_factor_one if one else _factor_blocks)(self.Lp, self.Li, self.Rp, self.Rk, self.Rq, self.Sp, Lx3)
        if np.any(bad >= 0):
            raise ConstraintError(
                "the system is singular: some part of the mesh has no constraint (add a handle on it)")
        self.n_factorizations += T
        return BatchedFactor(self, Lx3, T, B)


class BatchedFactor:
    """Cholesky factors of ``T`` matrices of one pattern (:meth:`BatchedCholesky.factor`)."""

    def __init__(self, owner: BatchedCholesky, Lx3: np.ndarray, T: int, B: int):
        self.owner, self.Lx3, self.T, self.B = owner, Lx3, T, B

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``X[t] = A_t^{-1} rhs[t]`` for ``rhs (T, n, C)``; returns ``(T, n, C)``."""
        o = self.owner
        rhs = np.asarray(rhs, dtype=np.float64)
        if rhs.ndim != 3 or rhs.shape[:2] != (self.T, o.n):
            raise UsageError(f"rhs: expected shape ({self.T}, {o.n}, columns), got {rhs.shape}")
        nblk, B, C = self.Lx3.shape[0], self.B, rhs.shape[2]
        Bm4 = np.zeros((nblk * B, o.n, C))
        Bm4[: self.T] = rhs
        Bm4 = np.ascontiguousarray(Bm4.reshape(nblk, B, o.n, C).transpose(0, 2, 3, 1))  # (nblk, n, C, B)
        X4 = np.empty_like(Bm4)
        (_solve_one if nblk == 1 else _solve_blocks)(o.Lp, o.Li, self.Lx3, o.perm, Bm4, X4)
        return X4.transpose(0, 3, 1, 2).reshape(nblk * B, o.n, C)[: self.T]

    def _lane(self, t: int) -> np.ndarray:
        blk, b = divmod(int(t), self.B)
        return self.Lx3[blk, :, b]

    def take(self, frames) -> "BatchedFactor":
        """The factors of ``frames`` (indices into this batch, repeats allowed), as a new batch."""
        frames = np.asarray(frames, dtype=np.int64)
        T = frames.size
        B = self.owner.blocks(max(T, 1))
        nblk = max(1, -(-T // B))
        Lx3 = np.empty((nblk, self.owner.nnz, B))
        src = frames[np.minimum(np.arange(nblk * B), T - 1)]  # the last block padded with its last frame
        _gather_lanes(self.Lx3, src // self.B, src % self.B, Lx3)
        return BatchedFactor(self.owner, Lx3, T, B)

    def replace(self, frames, other: "BatchedFactor") -> "BatchedFactor":
        """Put the factors of ``other`` (one per entry of ``frames``) in place of those of ``frames``; returns self."""
        for i, t in enumerate(np.asarray(frames, dtype=np.int64)):
            blk, b = divmod(int(t), self.B)
            self.Lx3[blk, :, b] = other._lane(i)
        return self
