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
with CHOLMOD the symbolic analysis of the first frame serves every frame
(a numeric refactorization per frame, several times cheaper than a full one;
without CHOLMOD each frame is factored from scratch by the chosen backend).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import os

from ..geometry import one_rings
from ..geometry.laplacian import CotanWeights
from ..linalg import CholeskyFactor, available_backends
from ..linalg import batched as _batched
from ..rotations import fit_rotations
from ._kernels import (covariance_batch, energy_batch, local_frames_batch, propagated_rhs,
                       propagated_rhs_frames, rhs_batch, scatter_solution)

__all__ = ["FrameSystem", "batched_local_frames", "cotan_backend"]

#: per-frame (cotan) systems kept by :meth:`FrameSystem.matrices` (the ALS iterations of a few keyframes)
MATRIX_CACHE = 4
#: a streamed frame whose cotan weights differ from those of the frame factored last by at most this
#: (max norm, relative to the largest weight) reuses that factor, refined against its own matrix
REUSE_TOLERANCE = 1e-9
#: iterative-refinement steps allowed to a reused factor before the frame is refactored after all
REFINE_STEPS = 3
#: a refinement has converged when its last correction is below this, relative to the solution (the
#: round-off floor of a correction is about cond(L) * 1e-16, ~1e-11 here; the error left is far smaller)
REFINE_TOL = 1e-10
#: cotan systems of many frames: ``"batched"`` factors a chunk's frames together on every core
#: (:class:`meshseq.linalg.batched.BatchedCholesky`, one symbolic analysis, exact per-frame factors);
#: ``"refactor"`` refactors one CHOLMOD factor frame by frame (the former path, kept as an option and as
#: the tests' second opinion).  ``MESHSEQ_COTAN_SOLVER`` overrides; "batched" needs numba and CHOLMOD.
COTAN_SOLVER = "refactor"


class _Refined:
    """A factor of a nearby matrix used for ``A`` by iterative refinement; ``fallback()`` gives an exact
    factor of ``A`` when the refinement does not converge in :data:`REFINE_STEPS` steps."""

    def __init__(self, factor, A, fallback):
        self.factor, self.A, self.fallback = factor, A, fallback

    def solve(self, B):
        X = self.factor.solve(B)
        scale = float(np.abs(X).max()) or 1.0
        for _ in range(REFINE_STEPS):
            dX = self.factor.solve(B - self.A @ X)
            X += dX
            if float(np.abs(dX).max()) <= REFINE_TOL * scale:
                return X
        return self.fallback().solve(B)


class _BatchedSystems:
    """Factored cotan systems of ``T`` frames (:meth:`FrameSystem._batch_systems`): ``data (T, nnz)`` their
    ``L_ff``; ``groups``: ``(frames, factor, exact)`` with a :class:`meshseq.linalg.batched.BatchedFactor`
    holding one factor per frame of ``frames``: its own (``exact``), or a nearby frame's, solved by
    iterative refinement against the frame's own matrix as :class:`_Refined` does (and factored after all
    when the refinement does not converge in :data:`REFINE_STEPS` steps)."""

    def __init__(self, system, data, groups):
        self.system, self.data, self.groups = system, data, groups

    def _matrix(self, t):
        ip, ind = self.system._ff[0], self.system._ff[1]
        nf = self.system.free.size
        return sp.csc_matrix((self.data[t], ind, ip), shape=(nf, nf))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``X[t] = L_ff(t)^{-1} rhs[t]`` for ``rhs (T, n_free, C)``."""
        X = np.empty_like(rhs)
        groups = []
        for frames, fac, exact in self.groups:
            X[frames] = fac.solve(rhs[frames])
            if exact:
                groups.append((frames, fac, exact))
                continue
            todo, sub = frames, fac
            scale = np.maximum(np.abs(X[todo]).max(axis=(1, 2)), 1e-300)
            for _ in range(REFINE_STEPS):
                res = np.stack([rhs[t] - self._matrix(t) @ X[t] for t in todo])
                X[todo] += (dX := sub.solve(res))
                ok = np.abs(dX).max(axis=(1, 2)) <= REFINE_TOL * scale
                if ok.any():
                    groups.append((todo[ok], sub.take(np.flatnonzero(ok)), False))
                todo, scale = todo[~ok], scale[~ok]
                if not todo.size:
                    break
                sub = sub.take(np.flatnonzero(~ok))
            if todo.size:  # not converged: these frames get their own factors from now on
                own = self.system._bc.factor(self.data[todo])
                self.system.n_factorizations += todo.size
                X[todo] = own.solve(rhs[todo])
                groups.append((todo, own, True))
        self.groups = groups
        return X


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
        self._template = self._stream = None  # cotan: the first factor, and the one refactored in place
        self._stream_w = None  # the weights the streamed factor was made from
        #: see :data:`REUSE_TOLERANCE` (0: refactor every streamed frame)
        self.reuse_tolerance = REUSE_TOLERANCE
        #: streamed frames that reused the previous factor
        self.n_reused = 0
        #: see :data:`COTAN_SOLVER`
        self.cotan_solver = os.environ.get("MESHSEQ_COTAN_SOLVER", COTAN_SOLVER)
        self._bc = None  # the BatchedCholesky of the cotan pattern, made on first use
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

    def _cotan(self, V: np.ndarray, stream: bool = False, w: np.ndarray | None = None):
        """``(W, degree, None, L_fc, factor)`` of one frame (cotan; ``w``: its weights' data when known);
        ``stream``: refactor the shared factor in place."""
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
            sw = self._stream_w
            if (stream and sw is not None and self.reuse_tolerance > 0
                    and float(np.abs(w - sw).max()) <= self.reuse_tolerance * float(np.abs(sw).max())):
                self.n_reused += 1
                return W, d, None, Lfc, _Refined(self._stream, Lff, lambda: self._factor(Lff, w, True))
            fac = self._factor(Lff, w, stream)
        return W, d, None, Lfc, fac

    def _factor(self, Lff, w, stream: bool):
        # the template gives its symbolic analysis to copies and is never refactored in place
        # unless it is the streamed factor itself
        if self._template is None:
            fac = self._template = CholeskyFactor(Lff, backend=self._cotan_backend, cholmod_mode="simplicial")
            if stream:
                self._stream = fac
        elif stream:
            if self._stream is None:
                fac = self._stream = self._template.refactor(Lff, copy=True)
            else:
                fac = self._stream.refactor(Lff)
        else:
            fac = self._template.refactor(Lff, copy=True)
        if stream:
            self._stream_w = w
        self.n_factorizations += 1
        return fac

    # -- cotan, many frames at once (COTAN_SOLVER = "batched") -------------
    def batched(self) -> bool:
        """Whether many-frame cotan solves go through :class:`meshseq.linalg.batched.BatchedCholesky`."""
        return (self._uniform is None and self.cotan_solver == "batched" and self.free.size > 0
                and _batched.available())

    def _lff_data(self, ws: np.ndarray) -> np.ndarray:
        """CSC data ``(T, nnz(L_ff))`` of the frames' ``L_ff`` from their weights ``ws (T, nnz(W))``
        (the degrees summed in the order of ``np.bincount``, as :meth:`_cotan` does)."""
        ip, ind, dst, src, ddst, drow = self._ff
        T = ws.shape[0]
        d = np.empty((T, self.n))
        for t in range(T):
            d[t] = np.bincount(self._wrow, weights=ws[t], minlength=self.n)
        data = np.empty((T, ind.size))
        data[:, dst] = -ws[:, src]
        data[:, ddst] = d[:, drow]
        return data

    def _free_rhs(self, ws: np.ndarray, b: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """``b_f - L_fc u_c`` of every frame, ``(T, n_free, 3)``, from ``b (n, T, 3)`` and ``Uc (T, k, 3)``."""
        fip, find, fsrc = self._fc
        nf, k = self.free.size, self.constrained.size
        out = np.empty((ws.shape[0], nf, 3))
        bf = b[self.free]
        for t in range(ws.shape[0]):
            out[t] = bf[:, t] - sp.csr_matrix((-ws[t, fsrc], find, fip), shape=(nf, k)) @ Uc[t]
        return out

    def _batch_systems(self, ws: np.ndarray) -> "_BatchedSystems":
        """The factored systems of frames with weights ``ws (T, nnz(W))`` (in :meth:`order_frames` order: a
        frame whose weights match the last factored one's within :attr:`reuse_tolerance` reuses its factor)."""
        data = self._lff_data(ws)
        if self._bc is None:
            nf = self.free.size
            self._bc = _batched.BatchedCholesky(sp.csc_matrix((data[0], self._ff[1], self._ff[0]), shape=(nf, nf)))
        T = ws.shape[0]
        rep = np.arange(T)
        if self.reuse_tolerance > 0:
            last = 0
            for t in range(1, T):
                if float(np.abs(ws[t] - ws[last]).max()) <= self.reuse_tolerance * float(np.abs(ws[last]).max()):
                    rep[t] = last
                else:
                    last = t
        uniq = np.flatnonzero(rep == np.arange(T))
        fac = self._bc.factor(data[uniq])
        self.n_factorizations += uniq.size
        groups = [(uniq, fac, True)]
        near = np.flatnonzero(rep != np.arange(T))
        if near.size:
            self.n_reused += near.size
            groups.append((near, fac.take(np.searchsorted(uniq, rep[near])), False))
        return _BatchedSystems(self, data, groups)

    def _frames_rhs(self, ws: np.ndarray, Vs: np.ndarray, D: np.ndarray | None) -> np.ndarray:
        """:meth:`rhs` of frames ``Vs (T, n, 3)`` each with its own weights ``ws``, ``(n, T, 3)``."""
        cw = self._cw
        b = np.empty((self.n, Vs.shape[0], 3))
        for t in range(Vs.shape[0]):
            W = sp.csr_matrix((ws[t], cw.indices, cw.indptr), shape=(self.n, self.n))
            d = np.bincount(self._wrow, weights=ws[t], minlength=self.n)
            b[:, t] = self.rhs((W, d, None, None, None), Vs[t : t + 1], None if D is None else D[t : t + 1])[:, 0]
        return b

    def _scatter(self, X: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """Positions ``(T, n, 3)`` from the free rows ``X (T, n_free, 3)`` and ``Uc (T, k, 3)``."""
        out = np.empty((X.shape[0], self.n, 3))
        out[:, self.free] = X
        out[:, self.constrained] = Uc
        return out

    def order_frames(self, Vs: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``frames`` reordered so that frames with the same cotan weights (a repeated cycle, a hold, a
        rigid motion) come one after another and share a factorization (see :data:`REUSE_TOLERANCE`);
        unchanged for uniform weights.  Groups keep the order of their first frame, frames in a group
        stay ascending.  Only the order changes, not the result: each frame is still solved with its own
        matrix."""
        frames = np.asarray(frames)
        if self._uniform is not None or frames.size < 3 or self.reuse_tolerance <= 0:
            return frames
        # fingerprint: the cotangents of a few hundred corners (a reused factor is checked on all weights later)
        F = self.F
        rng = np.random.default_rng(7)
        sub = F[rng.choice(F.shape[0], size=min(256, F.shape[0]), replace=False)]
        P = Vs[frames][:, sub]  # (T, s, 3, 3)
        a, b = P[:, :, 1] - P[:, :, 0], P[:, :, 2] - P[:, :, 0]
        dot = np.einsum("tsi,tsi->ts", a, b)
        cr = np.linalg.norm(np.cross(a, b), axis=-1)
        cot = dot / np.maximum(cr, 1e-300)
        key = np.round(np.arctan(cot) * 1e7).astype(np.int64)  # angle at one corner, to 1e-7 radians
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        rank = np.argsort(np.argsort(first))  # group number in order of first appearance
        return frames[np.argsort(rank[inv.ravel()], kind="stable")]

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
        factor once.  ``stream=True`` (many frames, each used once) refactors one shared factor in
        place and caches nothing: the result is valid until the next streamed call.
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
        if stream and self.batched():
            o = self.order_frames(Vs, np.arange(Vs.shape[0]))
            ws = np.stack([self._cw.data(V) for V in Vs[o]])
            Do = None if D is None else D[o]
            X = self._batch_systems(ws).solve(self._free_rhs(ws, self._frames_rhs(ws, Vs[o], Do), Uc[o]))
            out[o] = self._scatter(X, Uc[o])
            return out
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
        if self.batched() and Vs.shape[0] > 1:
            o = self.order_frames(Vs, np.arange(Vs.shape[0]))
            X = self._batch_systems(ws[o]).solve(self._free_rhs(ws[o], b[:, o], Uc[o]))
            out[o] = self._scatter(X, Uc[o])
            return out
        for t in self.order_frames(Vs, np.arange(Vs.shape[0])):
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
        if Vs.shape[0] > 1 and self.batched():  # every frame factored once (together) for all its iterations
            o = self.order_frames(Vs, np.arange(Vs.shape[0]))
            Vo, Uo, Uco = Vs[o], out[o], Uc[o]
            ws = np.stack([self._cw.data(V) for V in Vo])
            systems = self._batch_systems(ws)
            cw = self._cw
            for _ in range(its):
                R = np.stack([fit_rotations(covariance_batch(
                    sp.csr_matrix((ws[t], cw.indices, cw.indptr), shape=(self.n, self.n)), Vo[t : t + 1],
                    Uo[t : t + 1]))[0] for t in range(o.size)])
                Uo = self._scatter(systems.solve(self._free_rhs(ws, self._frames_rhs(ws, Vo, R), Uco)), Uco)
            out[o] = Uo
            return out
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
