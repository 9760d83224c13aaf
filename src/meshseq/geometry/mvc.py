"""Mean value coordinates for a closed triangle control mesh (Ju, Schaefer & Warren 2005)
and the generalized winding number used to test enclosure."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.jit import HAVE_NUMBA, use_numba

__all__ = ["mean_value_coordinates", "winding_numbers", "MVC_EPS"]

#: angular / relative tolerance of the on-vertex, on-face and coplanar cases
MVC_EPS = 1e-10
#: (points × faces) entries per vectorized block
_BLOCK = 400_000


def _chunks(p: int, m: int):
    step = max(1, _BLOCK // max(m, 1))
    for s in range(0, p, step):
        yield slice(s, min(p, s + step))


def _mvc_numpy(P, Vc, Fc, scale) -> np.ndarray:
    nc, m = Vc.shape[0], Fc.shape[0]
    inc = [sp.csr_matrix((np.ones(m), (np.arange(m), Fc[:, k])), shape=(m, nc)) for k in range(3)]
    out = np.zeros((P.shape[0], nc))
    for sl in _chunks(P.shape[0], m):
        out[sl] = _mvc_block(P[sl], Vc, Fc, scale, inc)
    return out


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
    Vc = np.ascontiguousarray(Vc, dtype=np.float64)
    Fc = np.ascontiguousarray(Fc, dtype=np.int64)
    scale = float(np.linalg.norm(Vc.max(0) - Vc.min(0))) or 1.0
    if use_numba():
        out = np.empty((P.shape[0], Vc.shape[0]))
        _mvc_nb(np.ascontiguousarray(P), Vc, Fc, scale, MVC_EPS, out)
        return out
    return _mvc_numpy(P, Vc, Fc, scale)


def _mvc_block(X, Vc, Fc, scale, inc) -> np.ndarray:
    nc = Vc.shape[0]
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
    return Wp / np.where(tot != 0, tot, 1.0)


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
    P = np.ascontiguousarray(P, dtype=np.float64)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    out = np.empty(P.shape[0])
    if use_numba():
        _winding_nb(P, V, F, out)
        return out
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


if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True)
    def _winding_nb(P, V, F, out):
        for p in range(P.shape[0]):
            x0 = P[p, 0]; x1 = P[p, 1]; x2 = P[p, 2]
            acc = 0.0
            for f in range(F.shape[0]):
                a = F[f, 0]; b = F[f, 1]; c = F[f, 2]
                ax = V[a, 0] - x0; ay = V[a, 1] - x1; az = V[a, 2] - x2
                bx = V[b, 0] - x0; by = V[b, 1] - x1; bz = V[b, 2] - x2
                cx = V[c, 0] - x0; cy = V[c, 1] - x1; cz = V[c, 2] - x2
                la = np.sqrt(ax * ax + ay * ay + az * az)
                lb = np.sqrt(bx * bx + by * by + bz * bz)
                lc = np.sqrt(cx * cx + cy * cy + cz * cz)
                num = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
                den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (ax * cx + ay * cy + az * cz) * lb
                       + (bx * cx + by * cy + bz * cz) * la)
                acc += np.arctan2(num, den)
            out[p] = acc / (2.0 * np.pi)

    @nb.njit(cache=True)
    def _mvc_nb(P, Vc, Fc, scale, eps, out):
        nc = Vc.shape[0]
        d = np.empty(nc)
        U = np.empty((nc, 3))
        th = np.empty(3)
        cc = np.empty(3)
        ss = np.empty(3)
        st = np.empty(3)
        for p in range(P.shape[0]):
            for j in range(nc):
                out[p, j] = 0.0
            onv = -1
            for j in range(nc):
                dx = Vc[j, 0] - P[p, 0]; dy = Vc[j, 1] - P[p, 1]; dz = Vc[j, 2] - P[p, 2]
                dj = np.sqrt(dx * dx + dy * dy + dz * dz)
                d[j] = dj
                if dj < eps * scale:
                    onv = j
                    break
                U[j, 0] = dx / dj; U[j, 1] = dy / dj; U[j, 2] = dz / dj
            if onv >= 0:
                out[p, onv] = 1.0
                continue
            for f in range(Fc.shape[0]):
                for i in range(3):
                    a = Fc[f, (i + 1) % 3]; b = Fc[f, (i + 2) % 3]
                    lx = U[a, 0] - U[b, 0]; ly = U[a, 1] - U[b, 1]; lz = U[a, 2] - U[b, 2]
                    l = np.sqrt(lx * lx + ly * ly + lz * lz)
                    th[i] = 2.0 * np.arcsin(min(l / 2.0, 1.0))
                    st[i] = np.sin(th[i])
                h = 0.5 * (th[0] + th[1] + th[2])
                v0 = Fc[f, 0]; v1 = Fc[f, 1]; v2 = Fc[f, 2]
                if np.pi - h < eps:
                    for j in range(nc):
                        out[p, j] = 0.0
                    out[p, v0] = st[0] * d[v2] * d[v1]
                    out[p, v1] = st[1] * d[v0] * d[v2]
                    out[p, v2] = st[2] * d[v1] * d[v0]
                    break
                det = (U[v0, 0] * (U[v1, 1] * U[v2, 2] - U[v1, 2] * U[v2, 1])
                       - U[v0, 1] * (U[v1, 0] * U[v2, 2] - U[v1, 2] * U[v2, 0])
                       + U[v0, 2] * (U[v1, 0] * U[v2, 1] - U[v1, 1] * U[v2, 0]))
                sg = 1.0 if det >= 0.0 else -1.0
                skip = False
                for i in range(3):
                    den = st[(i + 1) % 3] * st[(i + 2) % 3]
                    if den > 0.0:
                        ci = 2.0 * np.sin(h) * np.sin(h - th[i]) / den - 1.0
                    else:
                        ci = 1.0
                    ci = min(1.0, max(-1.0, ci))
                    cc[i] = ci
                    ss[i] = sg * np.sqrt(max(1.0 - ci * ci, 0.0))
                    if abs(ss[i]) <= eps:
                        skip = True
                if skip:
                    continue
                for i in range(3):
                    ip = (i + 1) % 3; im = (i + 2) % 3
                    vi = Fc[f, i]
                    out[p, vi] += (th[i] - cc[ip] * th[im] - cc[im] * th[ip]) / (d[vi] * st[ip] * ss[im])
            tot = 0.0
            for j in range(nc):
                tot += out[p, j]
            if tot != 0.0:
                for j in range(nc):
                    out[p, j] /= tot
else:  # pragma: no cover
    _winding_nb = None
    _mvc_nb = None
