"""Per-frame reconstruction (paper §3, step 5) and the shared ALS building blocks.

For a frame with original positions ``v`` and target rotations ``Δ_i`` the
positions ``u`` minimize eq. (1) in its energy form::

    sum_i sum_{j in N_i} w_ij || (u_j - u_i) - Δ_i (v_j - v_i) ||^2

with the handle vertices fixed.  The normal equations are ``L u = b`` with
``b_i = sum_j w_ij/2 (Δ_i + Δ_j)(v_i - v_j)``, computed here with sparse
products only (no per-edge Python loop)::

    b = ½ [ Δ_i (L v)_i + (W Δ)_i v_i − (W (Δ v))_i ]

With ``uniform`` weights ``L`` is the same for every frame and the constrained
set (the union of all handles) too, so ``L_ff`` is factored once and every
frame of a chunk is solved in one multi-column solve.  ``cotan`` weights
change per frame, but not the pattern of ``L_ff``: the weights are scattered
into a fixed CSR pattern (:class:`meshseq.geometry.laplacian.CotanWeights`),
the blocks ``L_ff`` / ``L_fc`` are filled through precomputed index maps, and
one symbolic analysis serves every frame: with CHOLMOD its numeric refactor, one
frame at a time; without it :class:`meshseq.linalg._ldl.SymbolicLDL` (a numeric
``L D L^T`` per frame, the frames of a ``solve_propagated`` call that need one
factored together on every core, no GIL).  Other backends factor from scratch.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import os

from ..geometry import one_rings
from ..geometry.laplacian import COT_CLAMP, CotanWeights
from ..core.errors import ConstraintError
from ..core.jit import use_numba
from ..linalg import CholeskyFactor, available_backends
from ..linalg._ldl import SymbolicLDL
from ..rotations import fit_rotations
from ._kernels import (covariance_batch, energy_batch, local_frames_batch, propagated_rhs,
                       propagated_rhs_frames, rhs_batch, scatter_solution)

__all__ = ["FrameSystem", "batched_local_frames", "cotan_backend"]

#: per-frame (cotan) systems kept by :meth:`FrameSystem.matrices` (the ALS iterations of a few keyframes)
MATRIX_CACHE = 4
#: a cotan frame whose weights are close to those of a kept factor's frame (:meth:`FrameSystem._find`) reuses it
#: as the preconditioner of a conjugate-gradient solve with its own matrix: "close" is at most this
#: fraction of the edges changing weight by more than :data:`REUSE_EDGE_CHANGE` (relative to
#: ``|w| + mean |w|``).  Measured (docs/benchmarks.md, "Cotan weights"): the two gallop cycles of the
#: horse and the elephant have no such edge between a frame and its twin one cycle later (CG then
#: converges in 2-3 iterations), neighbouring frames have 1.7-3.5 % (17-40 iterations).
REUSE_TOLERANCE = 1e-3
#: see :data:`REUSE_TOLERANCE`
REUSE_EDGE_CHANGE = 0.1
#: conjugate-gradient iterations allowed to a reused factor before the frame is refactored after all
#: (a CHOLMOD numeric refactor costs 11-14 of its 3-column solves on the horse and the elephant)
PCG_STEPS = 6
#: a system solved again and again (the ALS iterations of a keyframe or of a refined frame) gets its own
#: factor once the CG iterations spent on it pass this (about what a refactorization costs, see above)
PCG_BUDGET = 10
#: CG has converged when its last preconditioned residual (an estimate of the error left, the preconditioner
#: being a factor of a nearby matrix) is below this, relative to the solution (the round-off floor of a
#: correction is about cond(L) * 1e-16, ~1e-11 here)
PCG_TOL = 1e-10
#: cotan: the factors of earlier frames kept for reuse (by a later frame of the same weights, the
#: refinement of a frame, a frame of close weights) take at most this many bytes; the oldest go first
KEEP_FACTOR_BYTES = 512 * 2**20


def _factor_bytes(fac) -> int:
    """Memory of one factor like ``fac``: its ``L``'s numbers and row indices (CHOLMOD), else a guess from ``A``."""
    if fac.backend == "ldl":
        return 8 * (fac.symbolic.nnz_L + fac.n)
    if fac.backend == "cholmod":
        nnz = int(np.sum(fac._f.L().getnnz()))
    else:
        nnz = 5 * fac._A.nnz
    return 12 * nnz


def weights_close(w: np.ndarray, ref: np.ndarray, tolerance: float) -> bool:
    """Whether cotan weights ``w`` are close enough to ``ref`` for ``ref``'s factor to precondition ``w``'s
    system (see :data:`REUSE_TOLERANCE`)."""
    if tolerance <= 0:
        return False
    a = np.abs(ref)
    big = np.abs(w - ref) > REUSE_EDGE_CHANGE * (a + a.mean())
    return int(np.count_nonzero(big)) <= tolerance * w.size


class _Preconditioned:
    """A factor of a nearby matrix used for ``A``: conjugate gradients on ``A X = B`` (column by column, all
    columns at once) preconditioned by that factor, started from its solution; ``fallback()`` gives an
    exact factor of ``A`` when CG does not converge in :data:`PCG_STEPS` iterations, kept for later solves."""

    def __init__(self, system, factor, A, fallback):
        self.system, self.factor, self.A, self.fallback = system, factor, A, fallback
        self.exact = None
        self.spent = 0

    def solve(self, B):
        if self.exact is None and self.spent > PCG_BUDGET:
            self.exact = self.fallback()
        if self.exact is not None:
            return self.exact.solve(B)
        M, A = self.factor, self.A
        X = M.solve(B)
        R = B - A @ X
        Z = M.solve(R)
        scale = float(np.abs(X).max()) or 1.0
        P = Z.copy()
        rz = np.einsum("ij,ij->j", R, Z)
        for k in range(PCG_STEPS + 1):
            if float(np.abs(Z).max()) <= PCG_TOL * scale:
                self.system.n_pcg_iterations += k
                self.spent += k + 1
                return X
            if k == PCG_STEPS:
                break
            Q = A @ P
            pq = np.einsum("ij,ij->j", P, Q)
            alpha = np.divide(rz, pq, out=np.zeros_like(rz), where=pq > 0)
            X += alpha * P
            R -= alpha * Q
            Z = M.solve(R)
            rz2 = np.einsum("ij,ij->j", R, Z)
            P = Z + np.divide(rz2, rz, out=np.zeros_like(rz), where=rz > 0) * P
            rz = rz2
        self.system.n_pcg_iterations += PCG_STEPS
        self.system.n_pcg_failed += 1
        self.exact = self.fallback()
        return self.exact.solve(B)


class _LDLFactor:
    """One numeric factor of :class:`meshseq.linalg._ldl.SymbolicLDL` (the cotan systems' default): ``solve(B)``."""

    backend = "ldl"

    def __init__(self, symbolic, Lx, D):
        self.symbolic, self.Lx, self.D, self.n = symbolic, Lx, D, symbolic.n

    def solve(self, B):
        return self.symbolic.solve(self.Lx, self.D, B)

    __call__ = solve


def _not_positive_definite():
    return ConstraintError("the system is singular: some part of the mesh has no constraint (add a handle on it)")


def cotan_backend(backend: str = "auto") -> str:
    """The backend of the per-frame systems (uniform and cotan): for ``"auto"``, CHOLMOD when it imports and
    ``MESHSEQ_CHOLESKY`` does not name another backend.  Cotan: its numeric refactorization reuses one
    symbolic analysis (measured 6-10x cheaper than cholespy's full factorization); both: its explicit
    factor solves a chunk's columns with :func:`meshseq.linalg._trisolve.llt_solve` on every core
    (docs/benchmarks.md, "Reconstruction throughput")."""
    if backend != "auto":
        return backend
    want = os.environ.get("MESHSEQ_CHOLESKY", "")
    names = available_backends()
    if want in names:
        return want
    return "cholmod" if "cholmod" in names else "auto"


def batched_local_frames(Vs: np.ndarray, F: np.ndarray, rings) -> np.ndarray:
    """:func:`meshseq.geometry.local_frames` of several frames at once, ``(B, n, 3) -> (B, n, 3, 3)``."""
    return local_frames_batch(Vs, F, rings)


def _to_cols(X: np.ndarray) -> np.ndarray:
    """(B, n, ...) -> (n, B*prod(...)) contiguous."""
    B, n = X.shape[:2]
    return np.ascontiguousarray(np.moveaxis(X, 0, 1)).reshape(n, -1)


class FrameSystem:
    """Eq. (1) systems of one connectivity with a fixed constrained set; factor once (uniform), solve many.

    Parameters
    ----------
    F : (m, 3) int64
    n : int
        Number of vertices.
    constrained : (k,) int64
        Vertices fixed in every solve (the union of all handles), sorted unique.
    weights : {"uniform", "cotan"}
    backend : str
        :class:`meshseq.linalg.CholeskyFactor` backend.

    Attributes
    ----------
    free : (n - k,) int64
    n_factorizations : int
        How many numeric factorizations were made so far.
    """

    def __init__(self, F: np.ndarray, n: int, constrained, weights: str = "uniform", backend: str = "auto"):
        self.F = F
        self.n = int(n)
        self.weights = weights
        self.backend = backend
        self.constrained = np.unique(np.asarray(constrained, dtype=np.int64))
        mask = np.ones(self.n, bool)
        mask[self.constrained] = False
        self.free = np.flatnonzero(mask)
        self.rings = one_rings(F, self.n)
        self.n_factorizations = 0
        self._cache: dict = {}
        self._uniform = None
        self._template = None  # cotan: the first factor (its symbolic analysis serves every copy)
        #: cotan: factors kept for reuse, oldest first: ``(weights, fingerprint, factor)``, at most
        #: :data:`KEEP_FACTOR_BYTES` of them
        self._kept: list = []
        self._factor_bytes = 0
        #: see :data:`REUSE_TOLERANCE` (0: factor every frame, keep no factor)
        self.reuse_tolerance = REUSE_TOLERANCE
        #: frames solved with the kept factor of a frame of close weights (:class:`_Preconditioned`)
        self.n_reused = 0
        #: conjugate-gradient iterations of those solves, and those that did
        #: not converge (refactored after all)
        self.n_pcg_iterations = self.n_pcg_failed = 0
        if weights == "uniform":
            ip, ind = self.rings  # the uniform weights are the adjacency matrix: one_rings' own pattern
            W = sp.csr_matrix((np.ones(ind.size), ind, ip), shape=(self.n, self.n))
            self._uniform = self._build(W)
        else:
            self._init_cotan()

    def _init_cotan(self):
        """Patterns of ``W``, ``L_ff`` (CSC) and ``L_fc`` (CSR) and the maps that fill them from ``W``'s data."""
        cw = self._cw = CotanWeights(self.F, self.n)
        n, free, con = self.n, self.free, self.constrained
        self._wrow = np.repeat(np.arange(n), np.diff(cw.indptr))
        # entry numbers 1..nnz of W (0 would be dropped as a structural zero); the diagonal marked negative
        M = sp.csr_matrix((np.arange(1, cw.nnz + 1, dtype=np.float64), cw.indices, cw.indptr), shape=(n, n))
        Mf = M[free]
        P = (Mf[:, free] + sp.diags(-np.arange(1, free.size + 1, dtype=np.float64))).tocsc()
        P.sort_indices()
        off = P.data > 0
        self._ff = (P.indptr, P.indices, np.flatnonzero(off), P.data[off].astype(np.int64) - 1,
                    np.flatnonzero(~off), free[(-P.data[~off]).astype(np.int64) - 1])
        Q = Mf[:, con].tocsr()
        Q.sort_indices()
        self._fc = (Q.indptr, Q.indices, Q.data.astype(np.int64) - 1)
        self._cotan_backend = cotan_backend(self.backend)
        #: cotan factors by meshseq's own numeric L D L^T (:mod:`meshseq.linalg._ldl`: one symbolic analysis, a
        #: batch of frames factored in parallel without the GIL) when CHOLMOD is not installed and no backend was
        #: asked for.  Measured on the elephant (docs/benchmarks.md, "Cotan weights"): without CHOLMOD it halves the
        #: cotan edit (cholespy factors every frame from scratch); with CHOLMOD its numeric refactor one frame at a
        #: time was faster still (5.97 s wall / 5.30 s CPU against 8.39 / 6.00, load ~3), so CHOLMOD stays there
        names = available_backends()
        self._use_ldl = (self.backend == "auto" and use_numba() and "cholmod" not in names
                         and os.environ.get("MESHSEQ_CHOLESKY", "") not in names)
        self._ldl = None
        self._pre: dict = {}  # factors made by _prefactor for the frames about to be solved (hash of the weights)
        # entries of W compared first when looking for a kept factor of close weights
        self._fp_idx = np.sort(np.random.default_rng(11).choice(cw.nnz, size=min(2048, cw.nnz), replace=False))

    def _cotan(self, V: np.ndarray, stream: bool = False, w: np.ndarray | None = None):
        """``(W, degree, None, L_fc, factor)`` of one frame (cotan; ``w``: its weights' data when known): a kept
        factor when one fits (:meth:`_find`), else a new one.  ``stream`` is accepted for the callers that
        stream frames (nothing differs: every factor is kept within :data:`KEEP_FACTOR_BYTES`)."""
        cw = self._cw
        if w is None:
            w = cw.data(V)
        W = sp.csr_matrix((w, cw.indices, cw.indptr), shape=(self.n, self.n))
        d = np.bincount(self._wrow, weights=w, minlength=self.n)
        fac = None
        Lfc = None
        if self.free.size:
            ip, ind, dst, src, ddst, drow = self._ff
            data = np.empty(ind.size)
            data[dst] = -w[src]
            data[ddst] = d[drow]
            nf = self.free.size
            Lff = sp.csc_matrix((data, ind, ip), shape=(nf, nf))
            fip, find, fsrc = self._fc
            Lfc = sp.csr_matrix((-w[fsrc], find, fip), shape=(nf, self.constrained.size))
            fac = self._find(w, Lff)
            if fac is None:
                fac = self._factor(Lff, w)
        return W, d, None, Lfc, fac

    def _find(self, w, Lff):
        """A kept factor for weights ``w``: the factor itself when it was made from ``w``, a
        :class:`_Preconditioned` solver when from weights close to ``w`` (see :data:`REUSE_TOLERANCE`),
        else None.  Of several close ones, the one closest on the fingerprint entries is used."""
        pre = self._pre.pop(hash(w.tobytes()), None) if self._pre else None
        if pre is not None and np.array_equal(pre[0], w):
            return pre[1]
        fp = w[self._fp_idx]
        for kw, kfp, kfac in reversed(self._kept):
            if np.array_equal(fp, kfp) and np.array_equal(w, kw):
                return kfac
        best, key = None, None
        for i, (kw, kfp, kfac) in enumerate(self._kept):  # the closest on the fingerprint (ties: the newest)
            if weights_close(fp, kfp, self.reuse_tolerance):
                k = float(np.abs(fp - kfp).max())
                if key is None or k <= key:
                    best, key = i, k
        if best is not None and weights_close(w, self._kept[best][0], self.reuse_tolerance):
            self.n_reused += 1
            return _Preconditioned(self, self._kept[best][2], Lff, lambda: self._factor(Lff, w))
        return None

    def _factor(self, Lff, w):
        """A new exact factor of ``L_ff`` (weights ``w``), kept for later frames of the same or close weights."""
        if self._use_ldl:
            return self._factor_batch([Lff.data], [w])[0]
        if self._template is None:
            fac = self._template = CholeskyFactor(Lff, backend=self._cotan_backend, cholmod_mode="simplicial")
            self._factor_bytes = _factor_bytes(fac)
        else:  # the template is never refactored in place: it gives its symbolic analysis to the copies
            fac = self._template.refactor(Lff, copy=True)
        self.n_factorizations += 1
        self._keep(w, fac)
        return fac

    def _keep(self, w, fac):
        if self.reuse_tolerance > 0:
            self._kept.append((w, w[self._fp_idx], fac))
            budget = max(1, KEEP_FACTOR_BYTES // max(self._factor_bytes, 1))
            del self._kept[: max(0, len(self._kept) - budget)]

    def _factor_batch(self, datas, ws):
        """Exact :class:`_LDLFactor` s of the ``L_ff`` with CSC data ``datas`` (weights ``ws``), factored in parallel, kept."""
        self._symbolic(datas[0])
        LX, DX, bad = self._ldl.factor(np.stack(datas))
        if (bad >= 0).any():
            raise _not_positive_definite()
        # each factor its own arrays: a kept one must not hold its whole batch in memory
        out = [_LDLFactor(self._ldl, LX[j].copy(), DX[j].copy()) for j in range(len(datas))]
        del LX, DX
        self._factor_bytes = _factor_bytes(out[0])
        self.n_factorizations += len(out)
        for w, fac in zip(ws, out):
            self._keep(w, fac)
        return out

    def _symbolic(self, data):
        """The :class:`SymbolicLDL` of ``L_ff`` (made on first use from CSC data ``data`` of its pattern)."""
        if self._ldl is None:
            ip, ind = self._ff[:2]
            nf = self.free.size
            self._ldl = SymbolicLDL(sp.csc_matrix((np.asarray(data), ind, ip), shape=(nf, nf)))
        return self._ldl

    def _lff_data(self, w):
        """CSC data of ``L_ff`` for weights ``w`` (the pattern of ``_ff``)."""
        _, ind, dst, src, ddst, drow = self._ff
        d = np.bincount(self._wrow, weights=w, minlength=self.n)
        data = np.empty(ind.size)
        data[dst] = -w[src]
        data[ddst] = d[drow]
        return data

    def _prefactor(self, ws, order):
        """Factor at once (in parallel) the frames of ``order`` (rows of ``ws``) that :meth:`_find` would factor one
        by one as it meets them: those with neither a kept factor of the same weights nor one of close weights,
        earlier frames of ``order`` counted as kept.  Only with the LDL factors (:attr:`_use_ldl`)."""
        if not self._use_ldl or not self.free.size or len(order) < 2:
            return
        tol = self.reuse_tolerance
        known = [(kw, kfp) for kw, kfp, _ in self._kept]
        new = []
        for t in order:
            w = ws[t]
            fp = w[self._fp_idx]
            if any(np.array_equal(fp, kfp) and np.array_equal(w, kw) for kw, kfp in known):
                continue
            if tol > 0 and any(weights_close(fp, kfp, tol) and weights_close(w, kw, tol) for kw, kfp in known):
                continue
            new.append(t)
            if tol > 0:
                known.append((w, fp))
        if len(new) >= 2:
            # at most KEEP_FACTOR_BYTES of factors at once (a huge mesh: fewer per batch; the rest one by one in _find)
            S = self._symbolic(self._lff_data(ws[new[0]]))
            new = new[: max(2, KEEP_FACTOR_BYTES // (8 * (S.nnz_L + S.n)))]
            facs = self._factor_batch([self._lff_data(ws[t]) for t in new], [ws[t] for t in new])
            self._pre = {hash(ws[t].tobytes()): (ws[t], f) for t, f in zip(new, facs)}

    def order_frames(self, Vs: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``frames`` reordered so that frames with the same or nearly the same cotan weights (a repeated
        cycle, a hold, a rigid motion) come one after another and share a factorization (see
        :data:`REUSE_TOLERANCE`); unchanged for uniform weights.  Each group is the frames close to its
        first frame (the one factored); groups keep the order of their first frame, frames in a group stay
        ascending.  Only the order changes, not the result: each frame is still solved with its own matrix."""
        frames = np.asarray(frames)
        if self._uniform is not None or frames.size < 3 or self.reuse_tolerance <= 0:
            return frames
        # fingerprint: the clamped cotangents of a thousand corners (a reused factor is checked on all
        # weights later, and its CG solve falls back to a factorization when it does not converge)
        F = self.F
        rng = np.random.default_rng(7)
        sub = F[rng.choice(F.shape[0], size=min(1024, F.shape[0]), replace=False)]
        P = Vs[frames][:, sub]  # (T, s, 3, 3)
        a, b = P[:, :, 1] - P[:, :, 0], P[:, :, 2] - P[:, :, 0]
        dot = np.einsum("tsi,tsi->ts", a, b)
        cr = np.linalg.norm(np.cross(a, b), axis=-1)
        cot = np.where(np.abs(dot) <= COT_CLAMP * cr, dot / np.where(cr > 0, cr, 1.0), np.sign(dot) * COT_CLAMP)
        allowed = self.reuse_tolerance * cot.shape[1]
        reps: list[int] = []  # rows of cot: the first frame of every group
        group = np.empty(frames.size, np.int64)
        for t in range(frames.size):
            if reps:
                R = cot[reps]
                A = np.abs(R)
                big = np.abs(cot[t] - R) > REUSE_EDGE_CHANGE * (A + A.mean(axis=1, keepdims=True))
                ok = np.flatnonzero(np.count_nonzero(big, axis=1) <= allowed)
                if ok.size:
                    group[t] = ok[0]
                    continue
            group[t] = len(reps)
            reps.append(t)
        return frames[np.argsort(group, kind="stable")]

    # -- matrices ------------------------------------------------------------
    def _build(self, W):
        d = np.asarray(W.sum(axis=1)).ravel()
        L = (sp.diags(d) - W).tocsr()
        Lff = L[self.free][:, self.free].tocsc()
        Lfc = L[self.free][:, self.constrained].tocsr()
        fac = (CholeskyFactor(Lff, backend=cotan_backend(self.backend), cholmod_mode="simplicial")
               if self.free.size else None)
        self.n_factorizations += 1
        return W, d, L, Lfc, fac

    def matrices(self, V: np.ndarray, stream: bool = False):
        """``(W, degree, L, L_fc, factor)`` for a frame's positions ``V (n, 3)``.

        Uniform: the one factorization.  Cotan: built for ``V`` (``L`` is None: use ``W`` and
        ``degree``); the last :data:`MATRIX_CACHE` are kept, so the ALS iterations of a few keyframes
        factor once.  ``stream=True`` (many frames, each used once) caches nothing here; the factors
        themselves are kept either way (:meth:`_find`).
        """
        if self._uniform is not None:
            return self._uniform
        key = hash(V.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cotan(V, stream=stream)
            if not stream:
                self._cache[key] = hit
                while len(self._cache) > MATRIX_CACHE:
                    self._cache.pop(next(iter(self._cache)))
        return hit

    def weights_matrix(self, V: np.ndarray) -> sp.csr_matrix:
        """Edge weights ``W`` of a frame (no factorization)."""
        if self._uniform is not None:
            return self._uniform[0]
        return self._cw(V)

    # -- building blocks ---------------------------------------------------
    @staticmethod
    def rhs(mats, Vs: np.ndarray, D: np.ndarray | None) -> np.ndarray:
        """``b`` of the normal equations, laid out ``(n, B, 3)``, for frames ``Vs (B, n, 3)`` and rotations
        ``D (B, n, 3, 3)`` (``None``: identity, then ``b = L v``)."""
        W, d, _, _, _ = mats
        if D is None:
            X = _to_cols(Vs)
            return (d[:, None] * X - W @ X).reshape(Vs.shape[1], Vs.shape[0], 3)
        return rhs_batch(W, Vs, D)

    def solve_with(self, mats, Vs: np.ndarray, D: np.ndarray | None, Uc: np.ndarray) -> np.ndarray:
        """Positions of frames sharing ``mats``: ``Vs (B, n, 3)``, ``D (B, n, 3, 3)``, ``Uc (B, k, 3)``."""
        return self.solve_rhs(mats, self.rhs(mats, Vs, D), Uc)

    def solve_rhs(self, mats, b: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """Positions from a right-hand side ``b (n, B, 3)`` (see :meth:`rhs`) and handle positions ``Uc (B, k, 3)``."""
        return self._solve_free(mats, b.reshape(self.n, -1)[self.free], Uc)

    def _solve_free(self, mats, bf: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """Positions from the free rows ``bf (n_free, 3B)`` of the right-hand side and ``Uc (B, k, 3)``."""
        _, _, _, Lfc, fac = mats
        if fac is None:
            return scatter_solution(np.empty((0, 3 * Uc.shape[0])), self.free, Uc, self.constrained, self.n)
        bf -= Lfc @ _to_cols(Uc)
        return scatter_solution(fac.solve(bf), self.free, Uc, self.constrained, self.n)

    def solve(self, Vs: np.ndarray, D: np.ndarray | None, Uc: np.ndarray) -> np.ndarray:
        """Reconstruct frames ``Vs (B, n, 3)`` with rotations ``D`` and handle positions ``Uc (B, k, 3)``."""
        if self._uniform is not None:
            return self.solve_with(self._uniform, Vs, D, Uc)
        out = np.empty_like(Vs)
        stream = Vs.shape[0] > MATRIX_CACHE
        for t in self.order_frames(Vs, np.arange(Vs.shape[0])) if stream else range(Vs.shape[0]):
            mats = self.matrices(Vs[t], stream=stream)
            out[t] = self.solve_with(mats, Vs[t : t + 1], None if D is None else D[t : t + 1], Uc[t : t + 1])[0]
        return out

    def solve_propagated(self, Vs: np.ndarray, C: np.ndarray, keyvals: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """Reconstruct frames ``Vs (B, n, 3)`` whose rotations are the keyframe logarithms ``keyvals (K, n*3)``
        interpolated with coefficients ``C (B, K)`` (:func:`._kernels.propagated_deltas`), without
        forming the ``(B, n, 3, 3)`` rotations; handle positions ``Uc (B, k, 3)``."""
        rings = self.rings
        if self._uniform is not None:
            mats = self._uniform
            bf = propagated_rhs(mats[0], Vs, self.F, rings, C, keyvals, rows=self.free)  # free rows only
            return self._solve_free(mats, bf.reshape(self.free.size, -1), Uc)
        cw = self._cw  # its pattern is rings (both one_rings(F, n)): the weights line up with the ring entries
        ws = np.stack([cw.data(V) for V in Vs])
        b = propagated_rhs_frames(ws, Vs, self.F, rings, C, keyvals)
        out = np.empty_like(Vs)
        order = self.order_frames(Vs, np.arange(Vs.shape[0]))
        self._prefactor(ws, [t for t in order if hash(Vs[t].tobytes()) not in self._cache])
        for t in order:
            hit = self._cache.get(hash(Vs[t].tobytes()))
            mats = hit if hit is not None else self._cotan(Vs[t], stream=True, w=ws[t])
            out[t] = self.solve_rhs(mats, b[:, t : t + 1], Uc[t : t + 1])[0]
        return out

    @staticmethod
    def covariances(mats, Vs: np.ndarray, Us: np.ndarray) -> np.ndarray:
        """``S_i = sum_j w_ij (u_j - u_i)(v_j - v_i)^T`` for ``B`` frames, ``(B, n, 3, 3)``."""
        return covariance_batch(mats[0], Vs, Us)

    def rotations(self, Vs: np.ndarray, Us: np.ndarray) -> np.ndarray:
        """ALS local step: best rotation per vertex from rest ``Vs`` to ``Us``, ``(B, n, 3, 3)``."""
        if self._uniform is not None:
            return fit_rotations(self.covariances(self._uniform, Vs, Us))
        return np.stack([fit_rotations(covariance_batch(self.weights_matrix(Vs[t]), Vs[t : t + 1], Us[t : t + 1]))[0]
                         for t in range(Vs.shape[0])])

    def refine(self, Vs: np.ndarray, Us: np.ndarray, iterations: int) -> np.ndarray:
        """ALS iterations with the constrained vertices held where ``Us`` has them.

        Cotan: frame by frame, each frame's system built and factored once for all its iterations (the
        iterations of one frame do not depend on the other frames), not once per iteration."""
        Uc = Us[:, self.constrained]
        its = int(iterations)
        if self._uniform is not None or its <= 0:
            for _ in range(its):
                Us = self.solve(Vs, self.rotations(Vs, Us), Uc)
            return Us
        out = np.array(Us, dtype=np.float64, copy=True)
        stream = Vs.shape[0] > MATRIX_CACHE
        for t in self.order_frames(Vs, np.arange(Vs.shape[0])) if stream else range(Vs.shape[0]):
            mats = self.matrices(Vs[t], stream=stream)
            V, U = Vs[t : t + 1], out[t : t + 1]
            for _ in range(its):
                U = self.solve_with(mats, V, fit_rotations(covariance_batch(mats[0], V, U)), Uc[t : t + 1])
            out[t] = U[0]
        return out

    def distortion(self, Vs: np.ndarray, Us: np.ndarray) -> np.ndarray:
        """Eq. (2) energy of ``Us`` against rest ``Vs`` with optimal rotations, over the rest's
        ``sum w ||v_j - v_i||^2``; ``(B,)``, 0 for a rigid motion."""
        out = np.empty(Vs.shape[0])
        if self._uniform is not None:
            groups = [(self._uniform, slice(None))]
        else:
            groups = [((self.weights_matrix(Vs[t]),), slice(t, t + 1)) for t in range(Vs.shape[0])]
        for mats, sl in groups:
            W = mats[0]
            R = fit_rotations(covariance_batch(W, Vs[sl], Us[sl]))
            e, r = energy_batch(W, Vs[sl], Us[sl], R)
            out[sl] = np.where(r > 0, e / np.where(r > 0, r, 1.0), 0.0)
        return out
