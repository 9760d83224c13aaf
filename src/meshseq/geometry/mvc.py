"""Mean value coordinates for a closed triangle control mesh (Ju, Schaefer & Warren 2005)
and the generalized winding number used to test enclosure."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["mean_value_coordinates", "winding_numbers", "MVC_EPS"]

#: angular / relative tolerance of the on-vertex, on-face and coplanar cases
MVC_EPS = 1e-10
#: (points × faces) entries per vectorized block
_BLOCK = 400_000


def _chunks(p: int, m: int):
    step = max(1, _BLOCK // max(m, 1))
    for s in range(0, p, step):
        yield slice(s, min(p, s + step))


def mean_value_coordinates(P, Vc, Fc) -> np.ndarray:
    """Mean value coordinates of points with respect to a closed triangle mesh.

    Affine-reproducing: ``W @ Vc == P`` and rows sum to one, for points inside, on and (extended
    by the same formula, with some negative weights) outside the control mesh.  Points on a control
    vertex get that vertex's indicator; points on a control face get its barycentric coordinates.

    Parameters
    ----------
    P : (p, 3) float64
        Query points (fine-mesh vertices).
    Vc : (nc, 3) float64
        Control-mesh vertices.
    Fc : (mc, 3) int64
        Control-mesh triangles, closed and consistently oriented.

    Returns
    -------
    W : (p, nc) float64
        Dense weights.

    Examples
    --------
    >>> import numpy as np
    >>> Vc = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> Fc = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> W = mean_value_coordinates(np.array([[0.1, 0.2, 0.3]]), Vc, Fc)
    >>> bool(np.allclose(W @ Vc, [[0.1, 0.2, 0.3]]))
    True
    """
    P = np.asarray(P, dtype=np.float64)
    Vc = np.asarray(Vc, dtype=np.float64)
    Fc = np.asarray(Fc, dtype=np.int64)
    nc, m = Vc.shape[0], Fc.shape[0]
    scale = float(np.linalg.norm(Vc.max(0) - Vc.min(0))) or 1.0
    inc = [sp.csr_matrix((np.ones(m), (np.arange(m), Fc[:, k])), shape=(m, nc)) for k in range(3)]
    out = np.zeros((P.shape[0], nc))
    for sl in _chunks(P.shape[0], m):
        X = P[sl]
        D = Vc[None, :, :] - X[:, None, :]  # (p, nc, 3)
        d = np.linalg.norm(D, axis=2)
        on_v = d < MVC_EPS * scale
        dd = np.where(on_v, 1.0, d)
        Uv = D / dd[:, :, None]
        u = [Uv[:, Fc[:, k]] for k in range(3)]  # (p, m, 3)
        dk = [dd[:, Fc[:, k]] for k in range(3)]
        th = []
        for i in range(3):
            l = np.linalg.norm(u[(i + 1) % 3] - u[(i + 2) % 3], axis=2)
            th.append(2.0 * np.arcsin(np.minimum(l / 2.0, 1.0)))
        h = 0.5 * (th[0] + th[1] + th[2])
        on_f = (np.pi - h) < MVC_EPS
        sin_t = [np.sin(t) for t in th]
        det = np.einsum("pmi,pmi->pm", u[0], np.cross(u[1], u[2]))
        sgn = np.where(det >= 0, 1.0, -1.0)
        c, s = [], []
        for i in range(3):
            den = sin_t[(i + 1) % 3] * sin_t[(i + 2) % 3]
            ci = np.where(den > 0, 2.0 * np.sin(h) * np.sin(h - th[i]) / np.where(den > 0, den, 1.0) - 1.0, 1.0)
            ci = np.clip(ci, -1.0, 1.0)
            c.append(ci)
            s.append(sgn * np.sqrt(np.maximum(1.0 - ci * ci, 0.0)))
        skip = (np.abs(s[0]) <= MVC_EPS) | (np.abs(s[1]) <= MVC_EPS) | (np.abs(s[2]) <= MVC_EPS) | on_f
        Wp = np.zeros((X.shape[0], nc))
        for i in range(3):
            ip, im = (i + 1) % 3, (i + 2) % 3
            den = dk[i] * sin_t[ip] * s[im]
            wi = np.where(skip, 0.0, (th[i] - c[ip] * th[im] - c[im] * th[ip]) / np.where(skip, 1.0, den))
            Wp += np.asarray((inc[i].T @ wi.T).T)
        # points on a face: barycentric weights of the first such face
        rows_f = np.flatnonzero(on_f.any(axis=1))
        for r in rows_f:
            f = int(np.flatnonzero(on_f[r])[0])
            bw = np.array([sin_t[i][r, f] * dk[(i + 2) % 3][r, f] * dk[(i + 1) % 3][r, f] for i in range(3)])
            Wp[r] = 0.0
            Wp[r, Fc[f]] = bw
        # points on a vertex: its indicator
        rows_v = np.flatnonzero(on_v.any(axis=1))
        for r in rows_v:
            Wp[r] = 0.0
            Wp[r, int(np.argmin(d[r]))] = 1.0
        tot = Wp.sum(axis=1, keepdims=True)
        out[sl] = Wp / np.where(tot != 0, tot, 1.0)
    return out


def winding_numbers(P, V, F) -> np.ndarray:
    """Generalized winding number of each point with respect to a triangle mesh (Jacobson et al.
    2013: the sum of signed solid angles over 4π; 1 inside a closed outward-oriented mesh, 0 outside).

    Parameters
    ----------
    P : (p, 3) float64
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    w : (p,) float64
    """
    P = np.asarray(P, dtype=np.float64)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    out = np.empty(P.shape[0])
    A0, B0, C0 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    for sl in _chunks(P.shape[0], F.shape[0]):
        X = P[sl][:, None, :]
        a, b, c = A0[None] - X, B0[None] - X, C0[None] - X
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        num = np.einsum("pmi,pmi->pm", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pmi,pmi->pm", a, b) * lc + np.einsum("pmi,pmi->pm", a, c) * lb
               + np.einsum("pmi,pmi->pm", b, c) * la)
        out[sl] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out
