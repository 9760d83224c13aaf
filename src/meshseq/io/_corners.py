"""Face-corner attributes (UVs, normals) through triangulation, shared by the readers and writers.

A polygon file lists its corners polygon after polygon; after fan triangulation each triangle
corner is one of those polygon corners.  :func:`triangle_corners` gives, for every triangle corner,
the index of the polygon corner it came from, so a per-corner array follows the faces exactly.
"""

from __future__ import annotations

import numpy as np

from ..core.axes import to_y_up
from ..core.interop import per_vertex
from ._common import fan_triangulate, reverse_polygons

__all__ = ["triangle_corners", "expand", "per_vertex", "y_up"]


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


def y_up(seq, Vs: np.ndarray):
    """Positions (and normals) of ``seq`` turned so that its up axis is +Y, for the Y-up formats (glTF, Alembic).

    Returns ``(Vs, normals)``; a ``+Y`` sequence comes back as it is.
    """
    R = to_y_up(seq.up)
    if seq.up == "+Y":
        return Vs, seq.normals
    Vs = np.ascontiguousarray(Vs @ R.T.astype(Vs.dtype))
    N = None if seq.normals is None else seq.normals @ R.T
    return Vs, N
