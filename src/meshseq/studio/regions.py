"""Picking and region growing for handles: pure numpy/scipy, no viewer.

A handle is a set of vertices grown from one clicked vertex, either by a
Euclidean ball (``sphere``) kept to the surface piece that holds the seed, or
by ``k`` rings of the one-ring graph (``rings``, a combinatorial geodesic
disk).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..core.errors import UsageError
from ..geometry import adjacency_matrix

__all__ = [
    "grow_region",
    "pick_vertex",
    "ray_plane",
    "ring_region",
    "sphere_region",
    "vertex_graph",
]


def vertex_graph(F: np.ndarray, n: int) -> sp.csr_matrix:
    """Symmetric 0/1 adjacency of the mesh's edges (:func:`meshseq.geometry.adjacency_matrix`).

    Parameters
    ----------
    F : (m, 3) int64
        Triangles.
    n : int
        Number of vertices.

    Returns
    -------
    A : (n, n) csr_matrix
    """
    return adjacency_matrix(F, n)


def _check_seed(seed, n: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise UsageError(f"vertex id: expected an integer, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < n:
        raise UsageError(f"vertex id: expected 0..{n - 1}, got {seed}")
    return seed


def sphere_region(V: np.ndarray, A: sp.csr_matrix, seed: int, radius: float) -> np.ndarray:
    """Vertices within ``radius`` of vertex ``seed`` that are connected to it inside the ball.

    Keeping only the connected piece stops a ball on one foot from also
    catching the other foot when the two are close.

    Parameters
    ----------
    V : (n, 3) float64
        Positions of the frame the user clicked on.
    A : (n, n) csr_matrix
        Vertex adjacency (:func:`vertex_graph`).
    seed : int
        The clicked vertex.
    radius : float
        Ball radius, in the units of ``V`` (non-negative).

    Returns
    -------
    ids : (k,) int64
        Sorted, always containing ``seed``.
    """
    seed = _check_seed(seed, V.shape[0])
    radius = float(radius)
    if not np.isfinite(radius) or radius < 0:
        raise UsageError(f"radius: expected a non-negative number, got {radius!r}")
    inside = np.flatnonzero(np.linalg.norm(V - V[seed], axis=1) <= radius)
    sub = A[inside][:, inside]
    _, labels = connected_components(sub, directed=False)
    local_seed = int(np.searchsorted(inside, seed))
    return inside[labels == labels[local_seed]].astype(np.int64)


def ring_region(A: sp.csr_matrix, seed: int, rings: int) -> np.ndarray:
    """The ``rings``-ring neighbourhood of ``seed`` (graph distance ``<= rings``).

    Parameters
    ----------
    A : (n, n) csr_matrix
        Vertex adjacency.
    seed : int
    rings : int
        0 gives the seed alone.

    Returns
    -------
    ids : (k,) int64
        Sorted.

    Examples
    --------
    >>> import numpy as np
    >>> F = np.array([[0, 1, 2], [1, 3, 2], [2, 3, 4]])
    >>> ring_region(vertex_graph(F, 5), 0, 1).tolist()
    [0, 1, 2]
    """
    n = A.shape[0]
    seed = _check_seed(seed, n)
    if isinstance(rings, bool) or not isinstance(rings, (int, np.integer)) or rings < 0:
        raise UsageError(f"rings: expected a non-negative integer, got {rings!r}")
    dist = np.full(n, -1, np.int64)
    dist[seed] = 0
    front = np.array([seed])
    indptr, indices = A.indptr, A.indices
    for r in range(1, int(rings) + 1):
        if front.size == 0:
            break
        nb = np.concatenate([indices[indptr[v] : indptr[v + 1]] for v in front])
        nb = np.unique(nb)
        nb = nb[dist[nb] < 0]
        dist[nb] = r
        front = nb
    return np.flatnonzero(dist >= 0).astype(np.int64)


def grow_region(V, A, seed: int, mode: str = "sphere", radius: float = 0.05, rings: int = 2) -> np.ndarray:
    """Grow a handle from a clicked vertex: ``mode`` is ``"sphere"`` or ``"rings"``."""
    if mode == "sphere":
        return sphere_region(V, A, seed, radius)
    if mode == "rings":
        return ring_region(A, seed, rings)
    raise UsageError(f"region mode: expected 'sphere' or 'rings', got {mode!r}")


def pick_vertex(V: np.ndarray, F: np.ndarray, origin, direction) -> int | None:
    """The vertex under a click: nearest corner of the first triangle the ray hits.

    Parameters
    ----------
    V : (n, 3) float64
        Positions as displayed.
    F : (m, 3) int64
    origin, direction : (3,) array_like
        The click's ray in world coordinates (direction need not be unit).

    Returns
    -------
    int or None
        ``None`` when the ray misses the mesh.
    """
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    d = d / (np.linalg.norm(d) or 1.0)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.zeros_like(det)
    inv[ok] = 1.0 / det[ok]
    s = o - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return None
    k = int(np.flatnonzero(hit)[np.argmin(t[hit])])
    x = o + t[k] * d
    corners = F[k]
    return int(corners[np.argmin(np.linalg.norm(V[corners] - x, axis=1))])


def ray_plane(origin, direction, point, normal) -> np.ndarray | None:
    """Where a ray meets a plane, ``(3,)``; ``None`` when parallel or behind the origin."""
    o = np.asarray(origin, float)
    d = np.asarray(direction, float)
    nrm = np.asarray(normal, float)
    den = float(d @ nrm)
    if abs(den) < 1e-12:
        return None
    t = float((np.asarray(point, float) - o) @ nrm) / den
    if t <= 0:
        return None
    return o + t * d
