"""The reduced ARAP system: weights, Laplacian, free/constrained split and one factorization.

Energy (paper eq. 2, with edge weights ``w_ij``)::

    E(U, R) = sum_i sum_{j in N_i} w_ij || (u_j - u_i) - R_i (v_j - v_i) ||^2

The paper writes the rest edge in the rotation-invariant local frame of vertex ``i`` and lets
``R_i`` map the rest frame to the deformed one; that is the same energy with ``R_i`` the world-space
rotation rest -> deformed, which is what is stored everywhere here.

Positional constraints are hard, by elimination: with ``L = D - W`` split into free (f) and
constrained (c) rows, the global step solves ``L_ff U_f = b_f - L_fc U_c`` with one factorization of
``L_ff`` and the three coordinates (and any number of frames) as columns of one right-hand side.
Optional soft constraints add ``sum_k lambda_k ||u_k - t_k||^2`` to the energy (and
``diag(lambda) / 2`` to ``L_ff``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..core.errors import ConstraintError, UsageError
from ..geometry.laplacian import edge_weights
from ..linalg import CholeskyFactor
from ..rotations.fit import fit_rotations
from . import _kernels

__all__ = ["ArapSystem", "check_ids", "tie_break", "TIE_BREAK"]

#: relative diagonal added to covariances so that non-unique best rotations pick the one nearest I
TIE_BREAK = 1e-8


def tie_break(S: np.ndarray) -> np.ndarray:
    """``S + TIE_BREAK * ||S_i||_F * I`` per vertex (in place on a fresh array; returns it)."""
    nrm = np.sqrt(np.einsum("nij,nij->n", S, S))
    idx = np.arange(3)
    S[:, idx, idx] += (TIE_BREAK * nrm)[:, None]
    return S


def check_ids(ids, n: int, name: str = "constrained") -> np.ndarray:
    """Validate a list of vertex ids: 1-D integers in ``[0, n)``, no duplicates."""
    if ids is None:
        return np.zeros(0, np.int64)
    a = np.asarray(ids)
    if a.size == 0:
        return np.zeros(0, np.int64)
    if a.dtype.kind not in "iu":
        if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
            a = a.astype(np.int64)
        else:
            raise UsageError(f"{name}: expected integer vertex ids, got dtype {a.dtype}")
    a = a.astype(np.int64).ravel()
    bad = (a < 0) | (a >= n)
    if np.any(bad):
        raise UsageError(f"{name}: expected vertex ids in [0, {n}), got {int(a[bad][0])}")
    u, c = np.unique(a, return_counts=True)
    if np.any(c > 1):
        raise UsageError(f"{name}: expected distinct vertex ids, got {int(u[c > 1][0])} twice")
    return a


class ArapSystem:
    """Factor-once ARAP building blocks shared by the deformer, the spacetime editor and the studio.

    Parameters
    ----------
    V : (n, 3) float64
        Rest positions (trusted; validate at the boundary).
    F : (m, 3) int64
    constrained : (k,) int64
        Hard-constrained vertex ids.  Vertices in no face are added (held where the caller puts them)
        and listed in ``auto_anchored``.
    weights : {"uniform", "cotan"} or (n, n) sparse
        Edge weights; a sparse matrix is used as given (symmetric, non-negative).
    soft : (s,) int64, optional
        Softly constrained vertex ids (must not be in ``constrained``).
    soft_weights : float or (s,) float64
        ``lambda_k`` of the soft terms.
    backend : str
        :class:`meshseq.linalg.CholeskyFactor` backend.

    Attributes
    ----------
    n : int
    W, L : (n, n) csr_matrix
    indptr, indices, w : CSR arrays of ``W`` (one-ring structure and weights)
    rest_edges : (nnz, 3) float64
        ``v_j - v_i`` per directed edge of the rest mesh.
    constrained, free : int64 index arrays (sorted ``free``)
    factor : CholeskyFactor of ``L_ff`` (+ soft diagonal)
    """

    def __init__(self, V, F, constrained, weights="uniform", soft=None, soft_weights=1.0, backend: str = "auto"):
        V = np.ascontiguousarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        n = V.shape[0]
        self.n = n
        self.V = V
        self.F = F
        if isinstance(weights, str):
            W = edge_weights(V, F, weights)
            self.weights = weights
        elif sp.issparse(weights):
            W = sp.csr_matrix(weights, dtype=np.float64)
            if W.shape != (n, n):
                raise UsageError(f"weights: expected an ({n}, {n}) sparse matrix, got {W.shape}")
            W.sort_indices()
            self.weights = "custom"
        else:
            raise UsageError(f"weights: expected 'uniform', 'cotan' or a sparse matrix, got {type(weights).__name__}")
        self.W = W
        self.indptr = W.indptr.astype(np.int64)
        self.indices = W.indices.astype(np.int64)
        self.w = np.ascontiguousarray(W.data, dtype=np.float64)
        deg = np.asarray(W.sum(axis=1)).ravel()
        self.L = sp.csr_matrix(sp.diags(deg) - W)
        self.rest_edges = self.edges_of(V)
        c = check_ids(constrained, n, "constrained")
        isolated = np.flatnonzero(np.diff(self.indptr) == 0)
        extra = np.setdiff1d(isolated, c)
        self.auto_anchored = extra
        self.user_constrained = c
        self.constrained = np.concatenate([c, extra])
        mask = np.ones(n, bool)
        mask[self.constrained] = False
        self.free = np.flatnonzero(mask)
        self._check_components(mask)
        self.soft = check_ids(soft, n, "soft") if soft is not None else np.zeros(0, np.int64)
        if np.intersect1d(self.soft, self.constrained).size:
            raise UsageError("soft: expected vertices not in 'constrained', got an overlap")
        lam = np.broadcast_to(np.asarray(soft_weights, dtype=np.float64), self.soft.shape).copy()
        if np.any(~np.isfinite(lam)) or np.any(lam < 0):
            raise UsageError("soft_weights: expected finite non-negative weights")
        self.soft_weights = lam
        self._pos = -np.ones(n, np.int64)
        self._pos[self.free] = np.arange(self.free.size)
        Lc = self.L.tocsc()
        self.L_ff = Lc[self.free][:, self.free].tocsc()
        self.L_fc = self.L[self.free][:, self.constrained].tocsr()
        A = self.L_ff
        if self.soft.size:
            d = np.zeros(self.free.size)
            d[self._pos[self.soft]] = 0.5 * lam
            A = (A + sp.diags(d)).tocsc()
        self.factor = CholeskyFactor(A, backend=backend) if self.free.size else None
        self._rest_const = float(np.dot(self.w, np.einsum("ka,ka->k", self.rest_edges, self.rest_edges)))

    # ------------------------------------------------------------------ structure
    def _check_components(self, free_mask: np.ndarray) -> None:
        ncomp, labels = connected_components(self.W, directed=False)
        has = np.zeros(ncomp, bool)
        has[labels[~free_mask]] = True
        if not np.all(has):
            k = int(np.flatnonzero(~has)[0])
            members = np.flatnonzero(labels == k)
            raise ConstraintError(
                f"constrained: connected component {k} ({members.size} vertices, e.g. vertex {int(members[0])}) "
                "holds no constrained vertex, so its position is undetermined; add a handle on it"
            )

    def edges_of(self, X: np.ndarray) -> np.ndarray:
        """Directed edge vectors ``x_j - x_i`` of positions ``X`` (n, 3) -> (nnz, 3)."""
        rows = np.repeat(np.arange(self.n), np.diff(self.indptr))
        return np.ascontiguousarray(X[self.indices] - X[rows])

    def _edges(self, V_rest):
        return self.rest_edges if V_rest is None else self.edges_of(np.asarray(V_rest, dtype=np.float64))

    # ------------------------------------------------------------------ local step
    def covariance(self, U, V_rest=None) -> np.ndarray:
        """``S_i = sum_j w_ij (u_j - u_i)(v_j - v_i)^T`` for positions U (n, 3) -> (n, 3, 3)."""
        return _kernels.covariance(self.indptr, self.indices, self.w, np.ascontiguousarray(U, dtype=np.float64), self._edges(V_rest))

    def fit(self, U, V_rest=None) -> np.ndarray:
        """Local step: best rotation per vertex for positions U (n, 3) -> R (n, 3, 3).

        Ties (a rank-1 covariance, from collinear one-rings of degenerate faces) are broken towards
        the identity by adding ``TIE_BREAK * |S|`` to the diagonal; the energy it costs is of second
        order in ``TIE_BREAK`` (about 1e-16 relative).
        """
        S = _kernels.covariance(self.indptr, self.indices, self.w, np.ascontiguousarray(U, dtype=np.float64),
                                self._edges(V_rest), TIE_BREAK)
        return fit_rotations(S)

    def energy(self, U, R=None, V_rest=None) -> float:
        """Eq. (2) energy of U (n, 3) with rotations R (fitted when ``None``); soft terms not included."""
        U = np.ascontiguousarray(U, dtype=np.float64)
        E = self._edges(V_rest)
        if R is None:
            R = fit_rotations(_kernels.covariance(self.indptr, self.indices, self.w, U, E, TIE_BREAK))
        return float(np.sum(_kernels.energy_terms(self.indptr, self.indices, self.w, U, np.ascontiguousarray(R), E)))

    def energy_rhs(self, U, R) -> tuple[float, np.ndarray]:
        """``(energy(U, R), rhs(R))`` in one pass (own rest positions); for the ALS loop."""
        return _kernels.energy_rhs(self.indptr, self.indices, self.w, np.ascontiguousarray(U, dtype=np.float64),
                                   np.ascontiguousarray(R, dtype=np.float64), self.rest_edges)

    def soft_energy(self, U, soft_targets) -> float:
        """``sum_k lambda_k ||u_k - t_k||^2`` of the soft constraints."""
        if not self.soft.size:
            return 0.0
        d = np.asarray(U)[self.soft] - soft_targets
        return float(np.dot(self.soft_weights, np.einsum("ka,ka->k", d, d)))

    # ------------------------------------------------------------------ global step
    def rhs(self, R, V_rest=None) -> np.ndarray:
        """Right-hand side ``b_i = 1/2 sum_j w_ij (R_i + R_j)(v_i - v_j)``.

        Parameters
        ----------
        R : (n, 3, 3) or (T, n, 3, 3) float64
        V_rest : (n, 3) or (T, n, 3) float64, optional
            Rest positions (per frame); the system's own rest positions when absent.

        Returns
        -------
        b : (n, 3) or (T, n, 3) float64
        """
        R = np.asarray(R, dtype=np.float64)
        if R.ndim == 3:
            return _kernels.rhs(self.indptr, self.indices, self.w, np.ascontiguousarray(R), self._edges(None if V_rest is None else np.asarray(V_rest)))
        out = np.empty(R.shape[:2] + (3,))
        Vr = None if V_rest is None else np.asarray(V_rest, dtype=np.float64)
        for t in range(R.shape[0]):
            vt = None if Vr is None else (Vr if Vr.ndim == 2 else Vr[t])
            out[t] = _kernels.rhs(self.indptr, self.indices, self.w, np.ascontiguousarray(R[t]), self._edges(vt))
        return out

    def solve(self, b, constrained_positions, soft_targets=None) -> np.ndarray:
        """Global step: positions minimizing the energy for fixed rotations.

        Parameters
        ----------
        b : (n, 3) or (T, n, 3) float64
            From :meth:`rhs`.
        constrained_positions : (k, 3) or (T, k, 3) float64
            Positions of ``self.constrained`` (user ids first, then ``auto_anchored``).
        soft_targets : (s, 3) or (T, s, 3) float64, optional

        Returns
        -------
        U : (n, 3) or (T, n, 3) float64
            Constrained rows equal ``constrained_positions`` exactly.
        """
        b = np.asarray(b, dtype=np.float64)
        if self.soft.size and soft_targets is None:
            raise UsageError("soft_targets: expected (s, 3) positions for the soft constraints, got none")
        single = b.ndim == 2
        B = b[None] if single else b
        T = B.shape[0]
        C = np.asarray(constrained_positions, dtype=np.float64)
        C = np.broadcast_to(C if C.ndim == 3 else C[None], (T, self.constrained.size, 3))
        U = np.empty((T, self.n, 3))
        U[:, self.constrained] = C
        if self.free.size:
            if self.constrained.size:
                rhs = B[:, self.free] - np.stack([self.L_fc @ C[t] for t in range(T)])
            else:
                rhs = B[:, self.free].copy()
            if self.soft.size:
                St = np.asarray(soft_targets, dtype=np.float64)
                St = np.broadcast_to(St if St.ndim == 3 else St[None], (T, self.soft.size, 3))
                rhs[:, self._pos[self.soft]] += 0.5 * self.soft_weights[None, :, None] * St
            X = self.factor.solve(np.ascontiguousarray(rhs.transpose(1, 0, 2).reshape(self.free.size, 3 * T)))
            U[:, self.free] = X.reshape(self.free.size, T, 3).transpose(1, 0, 2)
        return U[0] if single else U
