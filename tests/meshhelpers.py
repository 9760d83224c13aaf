"""Small procedural test meshes for the geometry / deform tests (closed, open, with degenerate faces)."""

from __future__ import annotations


import numpy as np

from shared_data import data_path  # noqa: F401


def grid(nx: int = 8, ny: int = 5, size=(1.0, 0.6)):
    """Open flat grid in the xy plane; (V, F)."""
    xs = np.linspace(0, size[0], nx)
    ys = np.linspace(0, size[1], ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
    return V, F


def cylinder(nu: int = 12, nv: int = 10, r: float = 0.2, h: float = 1.0, capped: bool = True):
    """Tube along z, optionally closed with centre-vertex caps; (V, F)."""
    th = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    z = np.linspace(0, h, nv)
    V = np.stack([np.tile(r * np.cos(th), nv), np.tile(r * np.sin(th), nv), np.repeat(z, nu)], 1)
    F = []
    for j in range(nv - 1):
        for i in range(nu):
            a = j * nu + i
            b = j * nu + (i + 1) % nu
            F += [[a, b, b + nu], [a, b + nu, a + nu]]
    if capped:
        c0 = len(V)
        c1 = c0 + 1
        V = np.vstack([V, [[0, 0, 0], [0, 0, h]]])
        top = (nv - 1) * nu
        for i in range(nu):
            F.append([c0, (i + 1) % nu, i])
            F.append([c1, top + i, top + (i + 1) % nu])
    return V, np.asarray(F, dtype=np.int64)


def icosphere(level: int = 2, r: float = 1.0):
    """Closed genus-0 sphere; (V, F)."""
    t = (1 + 5 ** 0.5) / 2
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(level):
        cache = {}
        Vl = list(V)

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = (Vl[a] + Vl[b]) / 2
                Vl.append(m / np.linalg.norm(m))
                cache[key] = len(Vl) - 1
            return cache[key]

        NF = []
        for a, b, c in F:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            NF += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        V, F = np.array(Vl), np.array(NF)
    return r * V, F.astype(np.int64)


def with_degenerate(V, F):
    """Append a zero-area face (three collinear vertices) and a sliver face glued to the mesh; (V, F)."""
    n = len(V)
    a, b = F[0, 0], F[0, 1]
    m = (V[a] + V[b]) / 2
    sliver = m + 1e-9 * np.cross(V[b] - V[a], [0.0, 0.0, 1.0] if abs(V[b] - V[a])[2] < 0.9 else [1.0, 0, 0])
    V2 = np.vstack([V, m, sliver])
    F2 = np.vstack([F, [[a, b, n]], [[b, a, n + 1]], [[a, n, n + 1]]])
    return V2, F2.astype(np.int64)


def catalog():
    """Named meshes looped over by the invariant tests."""
    return {
        "grid_open": grid(),
        "cylinder_open": cylinder(capped=False),
        "cylinder_closed": cylinder(),
        "icosphere_closed": icosphere(2),
        "degenerate": with_degenerate(*cylinder()),
    }


def twist_ends(V, F):
    """(ids, targets): constrain both ends along the longest axis; move one end and twist it."""
    ax = int(np.argmax(V.max(0) - V.min(0)))
    x = V[:, ax]
    span = x.max() - x.min()
    lo = np.flatnonzero(x <= x.min() + 0.15 * span)
    hi = np.flatnonzero(x >= x.max() - 0.15 * span)
    ids = np.concatenate([lo, hi])
    c = V[hi].mean(0)
    th = 0.6
    axis = np.zeros(3)
    axis[ax] = 1
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    Rt = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
    off = np.zeros(3)
    off[(ax + 1) % 3] = 0.3 * span
    tg = np.concatenate([V[lo], (V[hi] - c) @ Rt.T + c + off])
    return ids, tg


def flipped_triangles(V, U, F) -> int:
    """Triangles whose normal in ``U`` points against their normal in ``V`` (a fold count independent of
    the library's)."""
    n0 = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n1 = np.cross(U[F[:, 1]] - U[F[:, 0]], U[F[:, 2]] - U[F[:, 0]])
    return int(np.count_nonzero(np.einsum("fi,fi->f", n0, n1) < 0))


def rot_x(a):
    """Rotation by ``a`` radians about x, (3, 3)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def folds_beyond_input(Vs, out, F, frames=None, window: int = 2, area_rtol: float = 1e-14) -> np.ndarray:
    """Per frame (``frames``, default all), the triangles folded in ``out`` against the input ``Vs`` (normals
    ``n_in · n_out < 0``) that the input itself does not turn over within ``window`` frames (``n_t ·
    n_{t±d} < 0``) and that are not degenerate in the input (doubled area below ``2 area_rtol diag^2``):
    the issue-9 fold bar, written out with numpy independently of ``meshseq.spacetime.quality``."""
    T = Vs.shape[0]
    frames = range(T) if frames is None else frames
    diag = float(np.linalg.norm(Vs[0].max(axis=0) - Vs[0].min(axis=0)))
    amin = 2.0 * area_rtol * diag * diag

    def nrm(X):
        return np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])

    out_counts = []
    for t in frames:
        ni, no = nrm(Vs[t]), nrm(out[t])
        bad = (np.einsum("fi,fi->f", ni, no) < 0) & (np.linalg.norm(ni, axis=1) > amin)
        for d in range(1, window + 1):
            for u in (t - d, t + d):
                if 0 <= u < T and bad.any():
                    bad &= np.einsum("fi,fi->f", ni, nrm(Vs[u])) >= 0
        out_counts.append(int(bad.sum()))
    return np.array(out_counts)


def mirrored_cap(target_level: int = 5):
    """A coarse icosphere (level 3) mapped onto a finer one (``target_level``, other connectivity) with its cap
    mirrored through x = 0, so that the cap is turned inside out on the target: ``(V, F, Vt, Ft, locator,
    face, pts, fixed, cap)``, where ``face``/``pts`` are the mapped points' target triangles and positions
    and ``fixed`` three marker vertices far below the cap.  The surface untangling's test case."""
    from meshseq.correspond.closest import SurfaceLocator

    V, F = icosphere(3)
    Vt, Ft = icosphere(target_level)
    P = V.copy()
    cap = V[:, 2] > 0.45 * np.linalg.norm(V, axis=1)
    P[cap, 0] *= -1.0
    loc = SurfaceLocator(Vt, Ft)
    face, _, pts, _ = loc.query(P)
    fixed = np.array([int(np.argmin(V[:, 2])), int(np.argmax(V[:, 0] - 3 * V[:, 2])), int(np.argmax(-V[:, 0] - 3 * V[:, 2]))])
    return V, F, Vt, Ft, loc, face, pts, fixed, cap


def near_and_folded(V, U, F):
    """Counted from scratch: (triangles turned by 72.5 - 90 degrees, triangles turned past 90 degrees) from ``V`` to ``U``."""
    a, b = V[F], U[F]
    ni = np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])
    no = np.cross(b[:, 1] - b[:, 0], b[:, 2] - b[:, 0])
    c = np.einsum("fi,fi->f", ni, no) / (np.linalg.norm(ni, axis=1) * np.linalg.norm(no, axis=1))
    return int(((c >= 0) & (c < 0.3)).sum()), int((c < 0).sum())
