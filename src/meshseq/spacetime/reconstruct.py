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
refactor per frame.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import edge_weights, one_rings
from ..linalg import CholeskyFactor
from ..rotations import fit_rotations
from ._kernels import covariance_batch, energy_batch, local_frames_batch, rhs_batch

__all__ = ["FrameSystem", "batched_local_frames"]


def batched_local_frames(Vs: np.ndarray, F: np.ndarray, rings) -> np.ndarray:
    """:func:`meshseq.geometry.local_frames` of several frames at once, ``(B, n, 3) -> (B, n, 3, 3)``."""
    return local_frames_batch(Vs, F, rings)


def _to_cols(X: np.ndarray) -> np.ndarray:
    """(B, n, ...) -> (n, B*prod(...)) contiguous."""
    B, n = X.shape[:2]
    return np.ascontiguousarray(np.moveaxis(X, 0, 1)).reshape(n, -1)


def _from_cols(Y: np.ndarray, B: int, tail: tuple) -> np.ndarray:
    n = Y.shape[0]
    return np.moveaxis(Y.reshape((n, B) + tail), 1, 0)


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
        if weights == "uniform":
            W = edge_weights(np.zeros((self.n, 3)), F, "uniform").tocsr().astype(np.float64)
            self._uniform = self._build(W)

    # -- matrices ------------------------------------------------------------
    def _build(self, W):
        d = np.asarray(W.sum(axis=1)).ravel()
        L = (sp.diags(d) - W).tocsr()
        Lff = L[self.free][:, self.free].tocsc()
        Lfc = L[self.free][:, self.constrained].tocsr()
        fac = CholeskyFactor(Lff, backend=self.backend) if self.free.size else None
        self.n_factorizations += 1
        return W, d, L, Lfc, fac

    def matrices(self, V: np.ndarray):
        """``(W, degree, L, L_fc, factor)`` for a frame's positions ``V (n, 3)``.

        Uniform: the one factorization.  Cotan: built for ``V``; the last few are kept, so the ALS
        iterations of one keyframe factor once.
        """
        if self._uniform is not None:
            return self._uniform
        key = hash(V.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            hit = self._build(edge_weights(V, self.F, self.weights).tocsr())
            self._cache[key] = hit
            while len(self._cache) > 4:
                self._cache.pop(next(iter(self._cache)))
        return hit

    def weights_matrix(self, V: np.ndarray) -> sp.csr_matrix:
        """Edge weights ``W`` of a frame (no factorization)."""
        if self._uniform is not None:
            return self._uniform[0]
        return edge_weights(V, self.F, self.weights).tocsr()

    # -- building blocks ---------------------------------------------------
    @staticmethod
    def rhs(mats, Vs: np.ndarray, D: np.ndarray | None) -> np.ndarray:
        """``b`` of the normal equations, laid out ``(n, B, 3)``, for frames ``Vs (B, n, 3)`` and rotations
        ``D (B, n, 3, 3)`` (``None``: identity, then ``b = L v``)."""
        W, d, L, _, _ = mats
        if D is None:
            return (L @ _to_cols(Vs)).reshape(Vs.shape[1], Vs.shape[0], 3)
        return rhs_batch(W, Vs, D)

    def solve_with(self, mats, Vs: np.ndarray, D: np.ndarray | None, Uc: np.ndarray) -> np.ndarray:
        """Positions of frames sharing ``mats``: ``Vs (B, n, 3)``, ``D (B, n, 3, 3)``, ``Uc (B, k, 3)``."""
        return self.solve_rhs(mats, self.rhs(mats, Vs, D), Uc)

    def solve_rhs(self, mats, b: np.ndarray, Uc: np.ndarray) -> np.ndarray:
        """Positions from a right-hand side ``b (n, B, 3)`` (see :meth:`rhs`) and handle positions ``Uc (B, k, 3)``."""
        _, _, _, Lfc, fac = mats
        B = b.shape[1]
        U = np.empty((B, self.n, 3))
        U[:, self.constrained] = Uc
        if fac is not None:
            rhs = b.reshape(self.n, -1)[self.free] - Lfc @ _to_cols(Uc)
            U[:, self.free] = _from_cols(fac.solve(rhs), B, (3,))
        return U

    def solve(self, Vs: np.ndarray, D: np.ndarray | None, Uc: np.ndarray) -> np.ndarray:
        """Reconstruct frames ``Vs (B, n, 3)`` with rotations ``D`` and handle positions ``Uc (B, k, 3)``."""
        if self._uniform is not None:
            return self.solve_with(self._uniform, Vs, D, Uc)
        out = np.empty_like(Vs)
        for t in range(Vs.shape[0]):
            mats = self.matrices(Vs[t])
            out[t] = self.solve_with(mats, Vs[t : t + 1], None if D is None else D[t : t + 1], Uc[t : t + 1])[0]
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
        """ALS iterations with the constrained vertices held where ``Us`` has them."""
        Uc = Us[:, self.constrained]
        for _ in range(int(iterations)):
            Us = self.solve(Vs, self.rotations(Vs, Us), Uc)
        return Us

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
