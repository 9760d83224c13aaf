"""Automatic closed control meshes that enclose a fine mesh (for the subspace solver)."""

from __future__ import annotations

import numpy as np

from ..errors import UsageError
from .frames import vertex_normals
from .mvc import winding_numbers

__all__ = ["control_mesh", "close_holes", "box_mesh", "signed_volume"]

#: a fine vertex counts as enclosed when its winding number exceeds this
INSIDE_WINDING = 0.5


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Signed volume of a closed triangle mesh (positive when outward oriented)."""
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0)


def close_holes(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fill every boundary loop with a fan around its centroid; ``(V', F')`` with the new vertices appended."""
    F = np.asarray(F, dtype=np.int64)
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(he, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    bnd = he[cnt[inv.ravel()] == 1]  # boundary half-edges a -> b (face on the left)
    if bnd.size == 0:
        return np.asarray(V, dtype=np.float64), F
    nxt = {int(a): int(b) for a, b in bnd}
    V2 = [np.asarray(V, dtype=np.float64)]
    newF = []
    seen = set()
    n = len(V)
    for start in list(nxt):
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        cur = nxt[start]
        while cur != start and cur not in seen and cur in nxt:
            loop.append(cur)
            seen.add(cur)
            cur = nxt[cur]
        if len(loop) < 3:
            continue
        cidx = n + len(V2) - 1
        V2.append(V[loop].mean(0)[None])
        for k in range(len(loop)):
            a, b = loop[k], loop[(k + 1) % len(loop)]
            newF.append([b, a, cidx])
    return np.vstack(V2), np.vstack([F, np.asarray(newF, dtype=np.int64).reshape(-1, 3)])


def box_mesh(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Closed outward-oriented box with corners ``lo``, ``hi`` (8 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    V = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.int64)
    if signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
    return V, F


def _convex_hull(V: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.spatial import ConvexHull, QhullError

    c = V.mean(0)
    diag = float(np.linalg.norm(V.max(0) - V.min(0))) or 1.0
    try:
        h = ConvexHull(V)
    except QhullError:  # flat or collinear points: a padded box
        return box_mesh(V.min(0) - pad * diag, V.max(0) + pad * diag)
    Vh = V[h.vertices]
    remap = -np.ones(len(V), np.int64)
    remap[h.vertices] = np.arange(len(h.vertices))
    Fh = remap[h.simplices]
    cen = Vh[Fh].mean(1)
    nrm = np.cross(Vh[Fh[:, 1]] - Vh[Fh[:, 0]], Vh[Fh[:, 2]] - Vh[Fh[:, 0]])
    flip = np.einsum("ij,ij->i", nrm, cen - c) < 0
    Fh[flip] = Fh[flip][:, ::-1]
    return c + (Vh - c) * (1.0 + pad), Fh


def control_mesh(V, F, target_faces: int = 300, max_steps: int = 12, margin: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """A coarse closed control mesh that encloses every vertex of ``(V, F)``.

    Holes are filled (fan around each boundary loop's centroid), the surface is simplified with
    ``fast-simplification`` to about ``target_faces`` triangles, and then inflated along its vertex
    normals (starting at ``margin`` × bounding-box diagonal; the offset grows by 1.2 per step, and by
    a further 1.5 at the control vertices nearest to fine vertices still outside) until the generalized winding
    number of every fine vertex exceeds 1/2.  Uniform inflation can fold concave regions of
    very thin parts; if enclosure is not reached in ``max_steps`` steps the padded convex hull is
    returned instead (always enclosing, but a poorer subspace); for flat input, a padded box.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    target_faces : int
    max_steps : int
    margin : float

    Returns
    -------
    Vc : (nc, 3) float64
    Fc : (mc, 3) int64
        Closed, outward oriented.
    """
    if target_faces < 4:
        raise UsageError(f"target_faces: expected at least 4, got {target_faces}")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    used = np.unique(F)
    diag = float(np.linalg.norm(V[used].max(0) - V[used].min(0))) or 1.0
    Vw, Fw = close_holes(V, F)
    try:
        import fast_simplification
    except ImportError:
        fast_simplification = None
    if fast_simplification is not None and len(Fw) > target_faces:
        Vc, Fc = fast_simplification.simplify(Vw.astype(np.float64), Fw.astype(np.int64), target_reduction=1.0 - target_faces / len(Fw))
        Vc = np.asarray(Vc, dtype=np.float64)
        Fc = np.asarray(Fc, dtype=np.int64)
    else:
        Vc, Fc = Vw, Fw
    # drop vertices no face uses
    keep = np.unique(Fc)
    remap = -np.ones(len(Vc), np.int64)
    remap[keep] = np.arange(keep.size)
    Vc, Fc = Vc[keep], remap[Fc]
    if signed_volume(Vc, Fc) < 0:
        Fc = Fc[:, ::-1].copy()
    N = vertex_normals(Vc, Fc)
    P = V[used]
    from scipy.spatial import cKDTree

    # per control vertex: the offset along its normal that clears the fine vertices near it
    k = min(3, len(Vc))
    _, nb = cKDTree(Vc).query(P, k=k)
    nb = nb.reshape(len(P), k)
    s = np.einsum("pki,pki->pk", P[:, None, :] - Vc[nb], N[nb])
    off = np.zeros(len(Vc))
    np.maximum.at(off, nb.ravel(), s.ravel())
    off += margin * diag
    for _ in range(max_steps):
        Vi = Vc + off[:, None] * N
        out = winding_numbers(P, Vi, Fc) <= INSIDE_WINDING
        if not np.any(out):
            return Vi, Fc
        # push out only where fine vertices are still outside
        grow = np.unique(nb[out].ravel())
        off[grow] = off[grow] * 1.3 + margin * diag
    # local offsets did not get there (typically a fold at a thin part): inflate uniformly
    off = margin * diag
    check = np.arange(len(P))
    for _ in range(3 * max_steps):
        Vi = Vc + off * N
        out = check[winding_numbers(P[check], Vi, Fc) <= INSIDE_WINDING]
        if out.size == 0:
            out = np.flatnonzero(winding_numbers(P, Vi, Fc) <= INSIDE_WINDING)
            if out.size == 0:
                return Vi, Fc
        check = out
        off *= 1.35
    return _convex_hull(P, 0.05)
