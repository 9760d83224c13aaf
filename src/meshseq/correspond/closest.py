"""Exact closest points on a triangle mesh: a k-d tree over the vertices proposes triangles, an exact
point–triangle test picks the nearest.

The k nearest vertices of a query give their incident triangles as candidates.  The closest point lies
in a triangle one of whose vertices is within ``d + h`` of the query (``d`` the best distance found,
``h`` the longest edge of the mesh over √3), so a query whose k-th neighbour is farther than that is exact;
the others are redone with a ball of that radius.  Degenerate (zero-area) triangles are handled as
segments.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import face_normals

__all__ = ["point_triangle", "SurfaceLocator", "closest_points"]


def point_triangle(P, A, B, C) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of triangles ``ABC`` to points ``P`` (all ``(k, 3)``), row by row.

    Returns
    -------
    Q : (k, 3) float64
        The closest points.
    W : (k, 3) float64
        Their barycentric coordinates (on A, B, C; non-negative, summing to 1).
    """
    P, A, B, C = (np.asarray(x, float) for x in (P, A, B, C))
    k = len(P)
    AB, AC, BC = B - A, C - A, C - B

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    def seg(X, D, Y):
        """parameter of the closest point of segment X + s D, s in [0, 1], to Y"""
        dd = dot(D, D)
        return np.clip(np.divide(dot(Y - X, D), dd, out=np.zeros(len(X)), where=dd > 0), 0.0, 1.0)

    # the three edges (always valid, also for degenerate triangles)
    s_ab = seg(A, AB, P)
    s_ac = seg(A, AC, P)
    s_bc = seg(B, BC, P)
    cand_W = np.stack([
        np.stack([1 - s_ab, s_ab, np.zeros(k)], 1),
        np.stack([1 - s_ac, np.zeros(k), s_ac], 1),
        np.stack([np.zeros(k), 1 - s_bc, s_bc], 1),
    ])
    # the interior: projection onto the plane when it falls inside
    d00, d01, d11 = dot(AB, AB), dot(AB, AC), dot(AC, AC)
    AP = P - A
    d20, d21 = dot(AP, AB), dot(AP, AC)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-30 * np.maximum(d00 * d11, 1e-300)
    v = np.divide(d11 * d20 - d01 * d21, den, out=np.full(k, -1.0), where=ok)
    w = np.divide(d00 * d21 - d01 * d20, den, out=np.full(k, -1.0), where=ok)
    inside = ok & (v >= 0) & (w >= 0) & (v + w <= 1)
    Wi = np.stack([1 - v - w, v, w], 1)
    cand_W = np.concatenate([cand_W, Wi[None]])
    Q = cand_W[..., 0:1] * A + cand_W[..., 1:2] * B + cand_W[..., 2:3] * C  # (4, k, 3)
    d2 = ((Q - P) ** 2).sum(-1)
    d2[3, ~inside] = np.inf
    best = np.argmin(d2, axis=0)
    r = np.arange(k)
    return Q[best, r], cand_W[best, r]


class SurfaceLocator:
    """Closest points on a fixed triangle mesh, many queries.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    k : int
        Nearest vertices whose triangles are tried first.
    """

    def __init__(self, V, F, k: int = 16):
        from scipy.spatial import cKDTree

        self.V = np.asarray(V, float)
        self.F = np.asarray(F, np.int64)
        self.k = int(min(k, len(self.V)))
        self.tree = cKDTree(self.V)
        m = len(self.F)
        rows = self.F.ravel()
        cols = np.repeat(np.arange(m), 3)
        self.vf = sp.csr_matrix((np.ones(3 * m), (rows, cols)), shape=(len(self.V), m))
        E = self.V[self.F[:, [1, 2, 0]]] - self.V[self.F]
        # every point of a triangle lies within (longest edge) / sqrt(3) of one of its vertices
        self.h = float(np.linalg.norm(E, axis=2).max()) / np.sqrt(3.0) * (1 + 1e-9)
        self.normals = face_normals(self.V, self.F)

    def _candidates(self, q, vids):
        """Distinct (query, face) pairs of the faces around vertices ``vids`` of queries ``q``."""
        faces = self.vf[vids]
        qf = np.repeat(q, np.diff(faces.indptr))
        key = np.unique(qf * len(self.F) + faces.indices)
        return key // len(self.F), key % len(self.F)

    def _best(self, P, q, f, nq, mask=None):
        Q, W = point_triangle(P[q], *(self.V[self.F[f, i]] for i in range(3)))
        d2 = ((Q - P[q]) ** 2).sum(1)
        if mask is not None:
            d2 = np.where(mask, d2, np.inf)
        order = np.lexsort((d2, q))
        q_s = q[order]
        first = np.r_[True, q_s[1:] != q_s[:-1]]
        sel = order[first]
        out_f = np.full(nq, -1)
        out_W = np.zeros((nq, 3))
        out_d = np.full(nq, np.inf)
        qq = q[sel]
        out_f[qq], out_W[qq], out_d[qq] = f[sel], W[sel], d2[sel]
        return out_f, out_W, np.sqrt(out_d)

    def query(self, P, normals=None, min_cos: float = 0.0, backend: str = "auto"):
        """Closest surface points of ``P`` (k, 3).

        With ``normals`` (k, 3), only triangles whose normal makes ``cos > min_cos`` with the query's
        normal count (found among the k nearest vertices' triangles, widened while none qualifies);
        a query with none gets face -1.

        Without normals the answer is exact: libigl's AABB tree when libigl imports (``backend="auto"``
        or ``"igl"``), else the k-d tree search above (``backend="kdtree"``).

        Returns
        -------
        face : (k,) int64
        bary : (k, 3) float64
        point : (k, 3) float64
        distance : (k,) float64
        """
        P = np.asarray(P, float)
        nq = len(P)
        if normals is None and backend in ("auto", "igl"):
            try:
                import igl
            except ImportError:
                if backend == "igl":
                    raise
            else:  # libigl's AABB tree (built once per locator): the same answer, faster
                if getattr(self, "_aabb", None) is None:
                    self._aabb = igl.AABB()
                    self._aabb.init(self.V, self.F)
                _, f, pts = self._aabb.squared_distance(self.V, self.F, P)
                f = np.asarray(f, np.int64).ravel()
                pts, W = point_triangle(P, *(self.V[self.F[f, i]] for i in range(3)))
                return f, W, pts, np.linalg.norm(pts - P, axis=1)
        dk, ik = self.tree.query(P, k=self.k)
        dk, ik = dk.reshape(nq, -1), ik.reshape(nq, -1)
        qf, ff = self._candidates(np.repeat(np.arange(nq), ik.shape[1]), ik.ravel())
        mask = None if normals is None else (np.einsum("ij,ij->i", self.normals[ff], normals[qf]) > min_cos)
        f, W, d = self._best(P, qf, ff, nq, mask)
        # exactness: every vertex within d + h must have been among the k nearest
        redo = np.where(~(dk[:, -1] >= d + self.h))[0]
        if len(redo):
            if normals is None:
                radius = d[redo] + self.h
            else:
                radius = np.where(np.isfinite(d[redo]), d[redo] + self.h, 8 * dk[redo, -1] + self.h)
            balls = self.tree.query_ball_point(P[redo], radius)
            lens = np.array([len(b) for b in balls])
            q2, f2 = self._candidates(np.repeat(np.arange(len(redo)), lens),
                                      np.concatenate([np.asarray(b, np.int64) for b in balls]))
            m2 = None if normals is None else (np.einsum("ij,ij->i", self.normals[f2], normals[redo][q2]) > min_cos)
            fr, Wr, dr = self._best(P[redo], q2, f2, len(redo), m2)
            better = dr < d[redo]
            idx = redo[better]
            f[idx], W[idx], d[idx] = fr[better], Wr[better], dr[better]
        pts = np.einsum("ij,ijk->ik", W, self.V[self.F[np.maximum(f, 0)]])
        return f, W, pts, d


def closest_points(P, V, F):
    """One-call :meth:`SurfaceLocator.query`: ``(face, bary, point, distance)`` of each row of ``P``."""
    return SurfaceLocator(V, F).query(P)
