"""Vertex adjacency of a triangle mesh: the 0/1 adjacency matrix and one-rings."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["adjacency_matrix", "one_rings", "edges"]


def edges(F: np.ndarray) -> np.ndarray:
    """Unique undirected edges.

    Parameters
    ----------
    F : (m, 3) int64

    Returns
    -------
    E : (e, 2) int64
        Each edge once, ``E[:, 0] < E[:, 1]``, sorted lexicographically.
    """
    F = np.asarray(F, dtype=np.int64)
    a, b = F.T.ravel(), F[:, [1, 2, 0]].T.ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keep = lo != hi  # faces with a repeated vertex
    lo, hi = lo[keep], hi[keep]
    # one int64 key per edge, sorted like the (lo, hi) pairs: 2-3x faster than np.unique(axis=0)
    m = int(hi.max()) + 1 if hi.size else 1
    key = np.unique(lo * m + hi)
    return np.stack([key // m, key % m], axis=1)


def adjacency_matrix(F: np.ndarray, n: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency.

    Parameters
    ----------
    F : (m, 3) int64
    n : int
        Number of vertices.

    Returns
    -------
    A : (n, n) csr_matrix float64
        ``A[i, j] == 1`` iff ``i`` and ``j`` share an edge; zero diagonal; sorted indices.

    Examples
    --------
    >>> import numpy as np
    >>> adjacency_matrix(np.array([[0, 1, 2]]), 3).toarray().astype(int).tolist()
    [[0, 1, 1], [1, 0, 1], [1, 1, 0]]
    """
    E = edges(F)
    i = np.concatenate([E[:, 0], E[:, 1]])
    j = np.concatenate([E[:, 1], E[:, 0]])
    A = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    A.sum_duplicates()
    A.sort_indices()
    return A


def one_rings(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Neighbours of every vertex in CSR form.

    Parameters
    ----------
    F : (m, 3) int64
    n : int

    Returns
    -------
    indptr : (n + 1,) int64
    indices : (nnz,) int64
        Neighbours of vertex ``i`` are ``indices[indptr[i]:indptr[i + 1]]``, sorted ascending.
    """
    A = adjacency_matrix(F, n)
    return A.indptr.astype(np.int64), A.indices.astype(np.int64)
