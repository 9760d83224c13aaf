"""Fold repair of a remeshed surface: tangential smoothing of the folded groups, kept on the target.

A map's folds (:func:`~meshseq.correspond.surface_map.folded_faces`: remeshed triangles facing against
the target under them) are pleats: the registered source crosses itself once projected.  Each round
moves the free vertices of the folded triangles and of the rings around them towards the mean of their
neighbours, only along the target's tangent plane (a plain Laplacian step would pull a thin limb's
vertices to its axis, and their closest points then land on the wrong side), and puts them back on the
target surface by exact closest points.  Marker vertices stay.  The round with the fewest folds is kept,
so the repair never adds folds.

On horse_gallop -> elephant_gallop (42 markers) it takes 1,576 folds to ~1,250 in 10 rounds; the rest
are where the elephant has a sheet the horse has not (the ear flaps over the shoulder, the rope tail,
the soles), and smoothing leaves them (docs/advanced.md).
"""

from __future__ import annotations

import numpy as np

from ..geometry import adjacency_matrix, face_normals
from .closest import SurfaceLocator, point_triangle

__all__ = ["untangle", "folded_faces", "ROUNDS", "RINGS"]

#: rounds of smoothing + projection (measured on horse -> elephant: 1,576 -> 1,253 folds at 5 rounds,
#: 1,261 at 10, 1,209 at 30; each round costs one closest-point query of the moved vertices)
ROUNDS = 10
#: rings of neighbours moved around the folded triangles (6 rings: no fewer folds, more vertices moved)
RINGS = 2


def folded_faces(V_mapped, F, Vt, Ft, face_of_vertex) -> np.ndarray:
    """Boolean per triangle of the remeshed surface ``(V_mapped, F)``: it faces against the target under it.

    A triangle is folded when its normal makes an obtuse angle with the mean normal of the target
    triangles its three vertices lie on.  Degenerate remeshed triangles count as folded.
    """
    n_src = face_normals(V_mapped, F, unit=False)
    n_tgt = face_normals(Vt, Ft)[face_of_vertex[F]].sum(1)
    return np.einsum("ij,ij->i", n_src, n_tgt) <= 0


def untangle(P, face, F, locator: SurfaceLocator, fixed=(), rounds: int = ROUNDS, rings: int = RINGS):
    """Repair folds of the surface ``(P, F)`` lying on ``locator``'s mesh.

    Parameters
    ----------
    P : (n, 3) float64
        Points on the target surface (one per source vertex).
    face : (n,) int64
        The target triangle of each point.
    F : (m, 3) int64
        The source connectivity.
    locator : SurfaceLocator
        Closest points on the target mesh.
    fixed : (k,) int
        Vertices that do not move (the markers).
    rounds, rings : int

    Returns
    -------
    face : (n,) int64
    bary : (n, 3) float64
    P : (n, 3) float64
    folds : list of int
        Fold count before the first round and after each round run.
    """
    P = np.array(P, float)
    face = np.array(face, np.int64)
    n = len(P)
    Vt, Ft = locator.V, locator.F
    Nt = face_normals(Vt, Ft)
    A = adjacency_matrix(F, n).tocsr().astype(float)
    deg = np.maximum(np.asarray(A.sum(1)).ravel(), 1.0)
    keep = np.ones(n, bool)
    keep[np.asarray(fixed, np.int64)] = False
    bary = _bary(P, face, Vt, Ft)

    folded = folded_faces(P, F, Vt, Ft, face)
    history = [int(folded.sum())]
    best = (history[0], face.copy(), bary.copy(), P.copy())
    for _ in range(int(rounds)):
        if not folded.any():
            break
        move = np.zeros(n, bool)
        move[F[folded].ravel()] = True
        for _ in range(int(rings)):
            move |= (A @ move.astype(float)) > 0
        idx = np.where(move & keep)[0]
        if not len(idx):
            break
        N = Nt[face[idx]]
        D = (A[idx] @ P) / deg[idx, None] - P[idx]
        D -= np.einsum("ij,ij->i", D, N)[:, None] * N
        f, W, pts, _ = locator.query(P[idx] + D)
        P[idx], face[idx], bary[idx] = pts, f, W
        folded = folded_faces(P, F, Vt, Ft, face)
        history.append(int(folded.sum()))
        if history[-1] < best[0]:
            best = (history[-1], face.copy(), bary.copy(), P.copy())
    _, face, bary, P = best
    return face, bary, P, history


def _bary(P, face, V, F):
    """Barycentric coordinates of points ``P`` lying in triangles ``face``."""
    _, W = point_triangle(P, *(V[F[face, i]] for i in range(3)))
    return W
