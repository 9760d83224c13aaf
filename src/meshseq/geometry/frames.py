"""Normals, per-vertex local frames and rotation-invariant local coordinates."""

from __future__ import annotations

import numpy as np

from .adjacency import one_rings

__all__ = ["face_normals", "vertex_normals", "local_frames", "local_coordinates"]


def face_normals(V: np.ndarray, F: np.ndarray, unit: bool = True) -> np.ndarray:
    """Face normals.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    unit : bool
        Normalize (zero-area faces get a zero normal); otherwise the length is twice the area.

    Returns
    -------
    N : (m, 3) float64
    """
    V = np.asarray(V, dtype=np.float64)
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    if unit:
        ln = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.divide(N, ln, out=np.zeros_like(N), where=ln > 0)
    return N


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    N : (n, 3) float64
        Unit length; vertices in no face (or only in zero-area faces) get ``(0, 0, 1)``.
    """
    V = np.asarray(V, dtype=np.float64)
    Fn = face_normals(V, F, unit=False)
    N = np.zeros_like(V)
    for k in range(3):
        np.add.at(N, F[:, k], Fn)
    ln = np.linalg.norm(N, axis=1, keepdims=True)
    bad = ln[:, 0] <= 0
    N = np.divide(N, ln, out=np.zeros_like(N), where=~bad[:, None])
    N[bad] = (0.0, 0.0, 1.0)
    return N


def _perpendicular(N: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each unit row of ``N``."""
    ax = np.zeros_like(N)
    ax[np.arange(len(N)), np.argmin(np.abs(N), axis=1)] = 1.0
    t = ax - np.einsum("ij,ij->i", ax, N)[:, None] * N
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def local_frames(V: np.ndarray, F: np.ndarray, rings: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Orthonormal per-vertex frames ``(b1, b2, N)`` as matrix columns.

    ``N`` is the vertex normal; ``b1`` is the edge to the first (lowest-index) neighbour projected
    onto the tangent plane, so the frame turns with the surface; ``b2 = N x b1``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    rings : (indptr, indices), optional
        Output of :func:`one_rings`.

    Returns
    -------
    Fr : (n, 3, 3) float64
        ``Fr[i] = [b1 | b2 | N]``; orthonormal with determinant +1.
    """
    V = np.asarray(V, dtype=np.float64)
    n = V.shape[0]
    N = vertex_normals(V, F)
    indptr, indices = rings if rings is not None else one_rings(F, n)
    has = indptr[1:] > indptr[:-1]
    first = np.arange(n)
    first[has] = indices[indptr[:-1][has]]
    e = V[first] - V
    t = e - np.einsum("ij,ij->i", e, N)[:, None] * N
    ln = np.linalg.norm(t, axis=1)
    el = np.linalg.norm(e, axis=1)
    ok = ln > 1e-8 * np.maximum(el, 1e-300)
    b1 = np.empty_like(V)
    b1[ok] = t[ok] / ln[ok, None]
    if not np.all(ok):
        b1[~ok] = _perpendicular(N[~ok])
    b2 = np.cross(N, b1)
    return np.stack([b1, b2, N], axis=2)


def local_coordinates(V: np.ndarray, F: np.ndarray, frames: np.ndarray | None = None,
                      rings: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation-invariant local coordinates ``v̂_{i→j} = Fr_i^T (v_j - v_i)`` (paper §2).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    frames : (n, 3, 3) float64, optional
        Output of :func:`local_frames` (computed when absent).
    rings : (indptr, indices), optional

    Returns
    -------
    indptr : (n + 1,) int64
    indices : (nnz,) int64
    coords : (nnz, 3) float64
        ``coords[k]`` for the directed edge ``i → indices[k]`` with ``indptr[i] <= k < indptr[i+1]``.
        Invariant under a rigid motion of ``V``.
    """
    V = np.asarray(V, dtype=np.float64)
    indptr, indices = rings if rings is not None else one_rings(F, V.shape[0])
    if frames is None:
        frames = local_frames(V, F, (indptr, indices))
    rows = np.repeat(np.arange(V.shape[0]), np.diff(indptr))
    e = V[indices] - V[rows]
    return indptr, indices, np.einsum("kji,kj->ki", frames[rows], e)
