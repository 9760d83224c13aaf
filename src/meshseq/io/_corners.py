"""Face-corner attributes (UVs, normals) through triangulation, shared by the readers and writers.

A polygon file lists its corners polygon after polygon; after fan triangulation each triangle
corner is one of those polygon corners.  :func:`triangle_corners` gives, for every triangle corner,
the index of the polygon corner it came from, so a per-corner array follows the faces exactly.
"""

from __future__ import annotations

import numpy as np

from ._common import fan_triangulate, reverse_polygons

__all__ = ["triangle_corners", "expand", "per_vertex", "UP_OF_TOKEN"]

#: the up axis a ``Y``/``Z`` token names (USD ``upAxis``)
UP_OF_TOKEN = {"Y": "+Y", "Z": "+Z"}


def triangle_corners(counts, path, reverse: bool = False) -> np.ndarray:
    """``(m, 3) int64``: the polygon corner behind each triangle corner (``reverse``: polygons flipped first)."""
    counts = np.asarray(counts, np.int64).ravel()
    c = np.arange(int(counts.sum()), dtype=np.int64)
    if reverse:
        c = reverse_polygons(counts, c, path)
    return fan_triangulate(counts, c, str(path), warn=False)


def expand(values, interpolation: str, corners: np.ndarray, F: np.ndarray, counts) -> np.ndarray | None:
    """A primvar-like array as one value per triangle corner, ``(m, 3, k)``; None for an unknown layout.

    ``interpolation``: ``"vertex"``/``"varying"`` (one per point), ``"faceVarying"`` (one per polygon
    corner), ``"uniform"`` (one per polygon), ``"constant"`` (one value).
    """
    v = np.asarray(values, np.float64)
    if v.ndim == 1:
        v = v[None]
    counts = np.asarray(counts, np.int64).ravel()
    if interpolation in ("vertex", "varying") and v.shape[0] > int(F.max()):
        return v[F]
    if interpolation == "faceVarying" and v.shape[0] == int(counts.sum()):
        return v[corners]
    if interpolation == "uniform" and v.shape[0] == counts.size:
        poly_of_corner = np.repeat(np.arange(counts.size), counts)
        return v[poly_of_corner[corners]]
    if interpolation == "constant" and v.shape[0] == 1:
        return np.broadcast_to(v[0], corners.shape + v.shape[1:]).copy()
    return None


def per_vertex(corner_values: np.ndarray, F: np.ndarray, n_vertices: int) -> np.ndarray | None:
    """``(n, k)`` when every vertex has the same value at all its corners (glTF needs that), else None."""
    k = corner_values.shape[-1]
    out = np.zeros((n_vertices, k))
    flat_f = F.ravel()
    flat_v = corner_values.reshape(-1, k)
    out[flat_f] = flat_v
    if not np.array_equal(out[flat_f], flat_v):
        return None
    return out


#: a proper rotation taking each up axis to +Y (integer entries: applying it is exact)
_TO_Y_UP = {
    "+Y": np.eye(3),
    "+Z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # (x, y, z) -> (x, z, -y), as Blender's Y-up exports
    "-Z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "-Y": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),
    "+X": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),
    "-X": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
}


def y_up(seq, Vs: np.ndarray):
    """Positions (and normals) of ``seq`` turned so that its up axis is +Y, for the Y-up formats (glTF, Alembic).

    Returns ``(Vs, normals)``; a ``+Y`` sequence comes back as it is.
    """
    R = _TO_Y_UP[seq.up]
    if seq.up == "+Y":
        return Vs, seq.normals
    Vs = np.ascontiguousarray(Vs @ R.T.astype(Vs.dtype))
    N = None if seq.normals is None else seq.normals @ R.T
    return Vs, N
