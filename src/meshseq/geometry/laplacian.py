"""Edge weights, graph and cotangent Laplacians, differential coordinates."""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.sparse as sp

from ..core.errors import UsageError
from ..core.jit import use_numba
from .adjacency import adjacency_matrix, one_rings

__all__ = ["edge_weights", "cotan_weights", "CotanWeights", "laplacian", "differential_coordinates", "COT_CLAMP", "WEIGHT_FLOOR"]

#: a single cotangent is clamped to [-COT_CLAMP, COT_CLAMP] (an angle of ~0.06 degrees)
COT_CLAMP = 1e3
#: an edge weight below WEIGHT_FLOOR * (mean weight) is raised to it, so the weighted
#: graph keeps the connectivity of the mesh (no negative weights, no disconnection)
WEIGHT_FLOOR = 1e-4

WeightKind = Literal["uniform", "cotan"]


def _corner_cotangents(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``(m, 3)``: the cotangent of every face's angle at corner ``k`` (opposite the edge ``(k+1, k+2)``),
    ``dot / |cross|`` limited to ``±COT_CLAMP`` without dividing by zero; 0 at a corner with a zero-length edge."""
    out = np.empty((F.shape[0], 3))
    for k in range(3):
        i, j, o = F[:, (k + 1) % 3], F[:, (k + 2) % 3], F[:, k]
        a = V[i] - V[o]
        b = V[j] - V[o]
        dot = np.einsum("ij,ij->i", a, b)
        cr = np.linalg.norm(np.cross(a, b), axis=1)
        scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        cot = np.where(np.abs(dot) <= COT_CLAMP * cr, dot / np.where(cr > 0, cr, 1.0), np.sign(dot) * COT_CLAMP)
        out[:, k] = np.where(scale > 0, cot, 0.0)
    return out


def cotan_weights(V: np.ndarray, F: np.ndarray, clamp: bool = True) -> sp.csr_matrix:
    """Cotangent edge weights ``w_ij = (cot a_ij + cot b_ij) / 2``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    clamp : bool
        Clamp every cotangent to ``±COT_CLAMP`` (zero-area and sliver faces stay finite) and raise
        weights below ``WEIGHT_FLOOR * mean`` (negative ones from obtuse pairs) to that floor.
        With ``clamp=False`` the raw sums are returned (zero-area faces still give finite values,
        because the cotangent of a degenerate corner is limited to ``±COT_CLAMP`` either way).

    Returns
    -------
    W : (n, n) csr_matrix float64
        Symmetric, zero diagonal, sorted indices; same sparsity as the adjacency matrix.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = V.shape[0]
    cots = _corner_cotangents(V, F)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j = F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cots[:, k], 0.5 * cots[:, k]]
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    keep = r != c  # a face with a repeated vertex has no self-edge
    # coo -> csr sums duplicates and keeps explicit zeros: the pattern is exactly the adjacency
    # (an edge whose cotangents cancel to 0 stays, and is raised to the floor below)
    W = sp.csr_matrix((v[keep], (r[keep], c[keep])), shape=(n, n))
    W.sum_duplicates()
    W.sort_indices()
    if clamp and W.nnz:
        mean = float(np.mean(np.abs(W.data))) or 1.0
        W.data = np.maximum(W.data, WEIGHT_FLOOR * mean)
    return W


def edge_weights(V: np.ndarray, F: np.ndarray, kind: WeightKind = "uniform") -> sp.csr_matrix:
    """Symmetric non-negative edge weights.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    kind : {"uniform", "cotan"}
        ``uniform``: 1 on every edge (the paper's eq. 1–2); ``cotan``: clamped cotangent weights.

    Returns
    -------
    W : (n, n) csr_matrix float64
        Symmetric, non-negative, finite, zero diagonal, sorted indices.
    """
    V = np.asarray(V, dtype=np.float64)
    if kind == "uniform":
        return adjacency_matrix(F, V.shape[0])
    if kind == "cotan":
        return cotan_weights(V, F, clamp=True)
    raise UsageError(f"weights: expected 'uniform' or 'cotan', got {kind!r}")


def laplacian(V: np.ndarray, F: np.ndarray, kind: WeightKind = "uniform", W: sp.csr_matrix | None = None) -> sp.csr_matrix:
    """Positive semi-definite Laplacian ``L = D - W``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    kind : {"uniform", "cotan"}
    W : (n, n) csr_matrix, optional
        Precomputed edge weights (then ``kind`` is ignored).

    Returns
    -------
    L : (n, n) csr_matrix float64
        Symmetric, ``L @ 1 == 0``, sorted indices.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> L = laplacian(V, np.array([[0, 1, 2]]))
    >>> L.toarray().tolist()
    [[2.0, -1.0, -1.0], [-1.0, 2.0, -1.0], [-1.0, -1.0, 2.0]]
    """
    if W is None:
        W = edge_weights(V, F, kind)
    L = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    L = sp.csr_matrix(L)
    L.sort_indices()
    return L


def differential_coordinates(V: np.ndarray, F: np.ndarray, kind: WeightKind = "uniform") -> np.ndarray:
    """Differential (Laplacian) coordinates ``delta = L V``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    kind : {"uniform", "cotan"}

    Returns
    -------
    delta : (n, 3) float64
        ``delta_i = sum_j w_ij (v_i - v_j)``.
    """
    return laplacian(V, F, kind) @ np.asarray(V, dtype=np.float64)


class CotanWeights:
    """:func:`cotan_weights` (clamped) of many frames of one connectivity, without rebuilding the sparse matrix.

    The CSR pattern and, for every face corner, the two entries its cotangent goes to are found once;
    each call then scatters the cotangents into a new data array (numba, or a numpy ``bincount``;
    ``MESHSEQ_NO_NUMBA=1``).  The result equals ``cotan_weights(V, F)`` to round-off (the sums are
    added in another order).

    Parameters
    ----------
    F : (m, 3) int64
    n : int
        Number of vertices.

    Attributes
    ----------
    indptr, indices : CSR pattern of the weight matrix (sorted indices; the adjacency of ``F``).

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.2]])
    >>> F = np.array([[0, 1, 2], [1, 3, 2]])
    >>> cw = CotanWeights(F, 4)
    >>> bool(abs(cw(V) - cotan_weights(V, F)).max() < 1e-15)
    True
    """

    def __init__(self, F: np.ndarray, n: int):
        F = np.asarray(F, dtype=np.int64)
        self.F = np.ascontiguousarray(F)
        self.n = int(n)
        # entry order exactly as cotan_weights builds it: for corner k, (i, j) then (j, i)
        r = np.stack([F[:, [(k + 1) % 3, (k + 2) % 3]] for k in range(3)], axis=1)  # (m, 3, 2): i, j
        rows = np.stack([r[..., 0], r[..., 1]], axis=-1)
        cols = np.stack([r[..., 1], r[..., 0]], axis=-1)
        keep = rows != cols
        key = rows * self.n + cols
        self.indptr, self.indices = one_rings(F, self.n)  # the pattern of cotan_weights: sorted, no self-edges
        uk = np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.indptr)) * self.n + self.indices
        pos = np.searchsorted(uk, key)
        #: (m, 3, 2) position in the data array of each corner's two entries (-1: a self-edge, dropped)
        self.pos = np.where(keep, pos, -1).astype(np.int64)
        self.nnz = int(uk.size)

    def data(self, V: np.ndarray) -> np.ndarray:
        """The CSR data array of the weights of ``V (n, 3)`` on :attr:`indptr` / :attr:`indices`."""
        V = np.ascontiguousarray(V, dtype=np.float64)
        if use_numba():
            w = np.zeros(self.nnz)
            _cotan_scatter_nb(V, self.F, self.pos, w, COT_CLAMP)
        else:
            vals = np.repeat(0.5 * _corner_cotangents(V, self.F)[..., None], 2, axis=2)  # (m, 3, 2)
            keep = self.pos >= 0
            w = np.bincount(self.pos[keep], weights=vals[keep], minlength=self.nnz)
        if w.size:
            mean = float(np.mean(np.abs(w))) or 1.0
            np.maximum(w, WEIGHT_FLOOR * mean, out=w)
        return w

    def __call__(self, V: np.ndarray) -> sp.csr_matrix:
        """The weight matrix of ``V (n, 3)``, as :func:`cotan_weights` ``(V, F)``."""
        return sp.csr_matrix((self.data(V), self.indices, self.indptr), shape=(self.n, self.n))


_SCATTER = None


def _cotan_scatter_nb(V, F, pos, w, clamp):
    """numba kernel of :meth:`CotanWeights.data` (compiled on first use: importing numba is slow)."""
    global _SCATTER
    if _SCATTER is None:
        import numba as nb

        _SCATTER = nb.njit(cache=True)(_cotan_scatter_py)
    _SCATTER(V, F, pos, w, clamp)


def _cotan_scatter_py(V, F, pos, w, clamp):
    """Scatter every corner's clamped half-cotangent into the CSR data ``w`` (plain Python; numba compiles it)."""
    for f in range(F.shape[0]):
        for k in range(3):
            i = F[f, (k + 1) % 3]
            j = F[f, (k + 2) % 3]
            o = F[f, k]
            ax = V[i, 0] - V[o, 0]; ay = V[i, 1] - V[o, 1]; az = V[i, 2] - V[o, 2]
            bx = V[j, 0] - V[o, 0]; by = V[j, 1] - V[o, 1]; bz = V[j, 2] - V[o, 2]
            dot = ax * bx + ay * by + az * bz
            cx = ay * bz - az * by; cy = az * bx - ax * bz; cz = ax * by - ay * bx
            cr = np.sqrt(cx * cx + cy * cy + cz * cz)
            scale = np.sqrt(ax * ax + ay * ay + az * az) * np.sqrt(bx * bx + by * by + bz * bz)
            if scale > 0:
                if abs(dot) <= clamp * cr:
                    cot = dot / (cr if cr > 0 else 1.0)
                else:
                    cot = np.sign(dot) * clamp
            else:
                cot = 0.0
            p = pos[f, k, 0]
            if p >= 0:
                w[p] += 0.5 * cot
                w[pos[f, k, 1]] += 0.5 * cot
