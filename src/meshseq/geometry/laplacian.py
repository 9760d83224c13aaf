"""Edge weights, graph and cotangent Laplacians, differential coordinates."""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.sparse as sp

from ..errors import UsageError
from .adjacency import adjacency_matrix

__all__ = ["edge_weights", "cotan_weights", "laplacian", "differential_coordinates", "COT_CLAMP", "WEIGHT_FLOOR"]

#: a single cotangent is clamped to [-COT_CLAMP, COT_CLAMP] (an angle of ~0.06 degrees)
COT_CLAMP = 1e3
#: an edge weight below WEIGHT_FLOOR * (mean weight) is raised to it, so the weighted
#: graph keeps the connectivity of the mesh (no negative weights, no disconnection)
WEIGHT_FLOOR = 1e-4

WeightKind = Literal["uniform", "cotan"]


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
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = F[:, (k + 1) % 3], F[:, (k + 2) % 3], F[:, k]
        a = V[i] - V[o]
        b = V[j] - V[o]
        dot = np.einsum("ij,ij->i", a, b)
        cr = np.linalg.norm(np.cross(a, b), axis=1)
        scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        # cot = dot / |cross|, limited to ±COT_CLAMP without dividing by zero
        lim = COT_CLAMP * cr
        cot = np.where(np.abs(dot) <= lim, dot / np.where(cr > 0, cr, 1.0), np.sign(dot) * COT_CLAMP)
        cot = np.where(scale > 0, cot, 0.0)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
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
