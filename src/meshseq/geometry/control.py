"""Automatic closed control meshes that enclose a fine mesh (for the subspace solver)."""

from __future__ import annotations

import numpy as np

from ..core._fileutil import atomic_path
from ..core.errors import UsageError
from .frames import vertex_normals
from .mvc import winding_numbers

__all__ = ["control_mesh", "cached_control_mesh", "close_holes", "box_mesh", "signed_volume"]

#: a fine vertex counts as enclosed when its winding number exceeds this
INSIDE_WINDING = 0.5
#: offset cage: voxels along the longest side, and the offset in voxels
OFFSET_RESOLUTION = 48
OFFSET_CELLS = 2.5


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


def _surface_samples(V: np.ndarray, F: np.ndarray, spacing: float) -> np.ndarray:
    """Vertices plus points on every face, no farther apart than about ``spacing``."""
    e = np.stack([np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1), np.linalg.norm(V[F[:, 2]] - V[F[:, 1]], axis=1),
                  np.linalg.norm(V[F[:, 0]] - V[F[:, 2]], axis=1)], 1).max(1)
    k = np.maximum(1, np.ceil(e / spacing)).astype(np.int64)
    out = [V[np.unique(F)], V[F].mean(axis=1)]
    for kk in np.unique(k[k > 1]):
        sel = F[k == kk]
        ij = np.array([(i, j) for i in range(kk + 1) for j in range(kk + 1 - i)], float) / kk
        bw = np.column_stack([1.0 - ij.sum(1), ij])  # (q, 3) barycentric
        out.append(np.einsum("qk,fkd->fqd", bw, V[sel]).reshape(-1, 3))
    return np.vstack(out)


def _offset_cage(V: np.ndarray, F: np.ndarray, resolution: int, offset_cells: float):
    """Closed surface about ``offset_cells`` voxels outside the (hole-filled) mesh: the outer boundary
    of the voxels near the surface plus everything they enclose, contoured from a smoothed indicator."""
    import pyvista as pv
    from scipy import ndimage
    from scipy.spatial import cKDTree

    lo, hi = V.min(0), V.max(0)
    h = float((hi - lo).max()) / resolution
    pad = int(np.ceil(offset_cells)) + 3
    dims = np.ceil((hi - lo) / h).astype(int) + 1 + 2 * pad
    origin = lo - pad * h
    tree = cKDTree(_surface_samples(V, F, 0.5 * h))
    axes = [origin[a] + h * np.arange(dims[a]) for a in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    dist, _ = tree.query(G, distance_upper_bound=(offset_cells + 1.0) * h)
    near = (dist <= offset_cells * h).reshape(tuple(dims))
    lab, _ = ndimage.label(~near)
    border = np.unique(np.concatenate([lab[0].ravel(), lab[-1].ravel(), lab[:, 0].ravel(), lab[:, -1].ravel(),
                                       lab[:, :, 0].ravel(), lab[:, :, -1].ravel()]))
    solid = ~np.isin(lab, border[border > 0])
    field = ndimage.gaussian_filter(solid.astype(np.float64), 0.7)
    img = pv.ImageData(dimensions=tuple(int(d) for d in dims), spacing=(h, h, h), origin=tuple(origin))
    img.point_data["f"] = field.ravel(order="F")
    iso = img.contour([0.5], scalars="f").triangulate().clean()
    faces = np.asarray(iso.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
    return np.asarray(iso.points, dtype=np.float64), faces


def control_mesh(V, F, target_faces: int = 300, max_steps: int = 12, margin: float = 0.01,
                 method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """A coarse closed control mesh that encloses every vertex of ``(V, F)``.

    1. Holes are filled (a fan around each boundary loop's centroid).
    2. ``method="offset"`` (the default ``"auto"`` when pyvista imports): an offset surface, the outer
       boundary of the voxels (``OFFSET_RESOLUTION`` along the longest side) within ``OFFSET_CELLS``
       voxels of the surface plus all they enclose, contoured from a lightly smoothed indicator. It
       is closed, free of self-intersection and smooth, so the cage built from it keeps the mean value
       coordinates well behaved (weights within about [-0.4, 0.7] on the data meshes, against
       hundreds without this step). ``method="simplify"`` skips it.
    3. The surface is simplified with ``fast-simplification`` to about ``target_faces`` triangles.
    4. Inflation until the generalized winding number of every fine vertex exceeds 1/2: each control
       vertex moves along its normal by its own offset (the largest height above it of the fine
       vertices it is among the 3 nearest to, plus ``margin`` × bounding-box diagonal), grown
       (× 1.3 + margin) near fine vertices still outside, for ``max_steps`` steps; failing that a
       uniform inflation (× 1.35 per step, up to ``3 * max_steps`` steps); failing that the padded
       convex hull (a padded box for flat input).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    target_faces : int
    max_steps : int
    margin : float
    method : {"auto", "offset", "simplify"}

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
    if method not in ("auto", "offset", "simplify"):
        raise UsageError(f"method: expected 'auto', 'offset' or 'simplify', got {method!r}")
    if method in ("auto", "offset"):
        try:
            Vw, Fw = _offset_cage(Vw, Fw, OFFSET_RESOLUTION, OFFSET_CELLS)
        except ImportError:
            if method == "offset":
                raise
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


#: bump when control_mesh() changes what it returns (invalidates the disk cache)
CACHE_VERSION = 1
#: cages kept in memory (oldest dropped first)
MEMORY_CACHE_SIZE = 16
_MEMORY_CACHE: dict = {}


def cache_dir():
    """Folder of the on-disk control-mesh cache: ``$MESHSEQ_CACHE_DIR/control_mesh`` or
    ``~/.cache/meshseq/control_mesh`` (``$XDG_CACHE_HOME`` respected); ``MESHSEQ_CACHE_DIR=off`` disables it."""
    import os
    from pathlib import Path

    root = os.environ.get("MESHSEQ_CACHE_DIR")
    if root == "off":
        return None
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "meshseq"
    return Path(root) / "control_mesh"


def _remember(key: str, out) -> None:
    """Keep ``out`` in the memory cache, which holds the last :data:`MEMORY_CACHE_SIZE` cages."""
    _MEMORY_CACHE[key] = out
    while len(_MEMORY_CACHE) > MEMORY_CACHE_SIZE:
        _MEMORY_CACHE.pop(next(iter(_MEMORY_CACHE)))


def cached_control_mesh(V, F, **options) -> tuple[np.ndarray, np.ndarray]:
    """:func:`control_mesh`, remembered in memory and on disk under a hash of ``(V, F, options)``.

    Building the cage (voxel offset surface, simplification, inflation) costs seconds on a 10k-vertex
    mesh; editing the same sequence again reuses it.  A cache file that cannot be read or written is
    ignored (the cage is then built).
    """
    import hashlib

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    h = hashlib.sha1()
    h.update(f"v{CACHE_VERSION}{V.shape}{F.shape}{sorted(options.items())}".encode())
    h.update(V.tobytes())
    h.update(F.tobytes())
    key = h.hexdigest()
    hit = _MEMORY_CACHE.get(key)
    if hit is not None:
        return hit[0].copy(), hit[1].copy()
    folder = cache_dir()
    path = None if folder is None else folder / f"{key}.npz"
    if path is not None and path.exists():
        try:
            with np.load(path) as z:
                out = (np.asarray(z["Vc"], np.float64), np.asarray(z["Fc"], np.int64))
            _remember(key, out)
            return out[0].copy(), out[1].copy()
        except (OSError, KeyError, ValueError):
            pass
    out = control_mesh(V, F, **options)
    _remember(key, out)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, Vc=out[0], Fc=out[1])
        except OSError:
            pass
    return out[0].copy(), out[1].copy()
