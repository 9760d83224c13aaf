"""Helpers shared by the format modules: finishing a read, faces from elsewhere, polygons, outputs.

Outputs are checked with :func:`meshseq._fileutil.check_output` (the one check, shared with the
command line); the writers pass ``overwrite_hint`` on so that a command can word it its way.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence, MeshWarning, validate_groups, validate_mesh

__all__ = [
    "DEFAULT_FPS",
    "finish",
    "fan_triangulate",
    "resolve_faces",
    "OVERWRITE_HINT",
    "require",
    "float32_frames",
    "reverse_polygons",
]

#: frames per second when a file does not say
DEFAULT_FPS = 30.0
#: how a library caller allows replacing an existing output (the writers' default ``overwrite_hint``)
OVERWRITE_HINT = "pass overwrite=True"


def finish(Vs, F, path, fps=None, name=None, groups=None, file_fps=None, **attrs) -> MeshSequence:
    """Validate what a reader produced (with warnings) and build the sequence.

    Parameters
    ----------
    Vs : (T, n, 3) or (n, 3) array_like of float
    F : (m, 3) array_like of int
    path : str or Path
        The file read, for messages.
    fps : float, optional
        The caller's ``fps=``; wins over ``file_fps``.
    file_fps : float, optional
        What the file says.
    **attrs
        Scene attributes and corner arrays the file gives (``up``, ``meters_per_unit``,
        ``start_frame``, ``uvs``, ``normals``), checked by :class:`MeshSequence`.
    """
    Vs, F = validate_mesh(Vs, F, source=str(path), warn=True)
    rate = fps if fps is not None else (file_fps if file_fps is not None else DEFAULT_FPS)
    if name is None:
        name = Path(str(path)).stem or None
    groups = validate_groups(groups, Vs.shape[1], source=str(path)) if groups else {}
    return MeshSequence(Vs, F, fps=rate, name=name, groups=groups, _validated=True, **attrs)


def fan_triangulate(counts, indices, path, warn: bool = True) -> np.ndarray:
    """Triangles from polygons given as face sizes and a flat index list.

    Parameters
    ----------
    counts : (p,) array_like of int
        Number of corners of each polygon (each at least 3).
    indices : (sum(counts),) array_like of int
        Corner vertex indices, polygon after polygon.
    path : str
        For messages.
    warn : bool
        Warn (:class:`MeshWarning`) when some polygon had more than three corners.

    Returns
    -------
    F : (m, 3) int64
        Polygon ``(a, b, c, d, ...)`` becomes ``(a, b, c), (a, c, d), ...``.
    """
    counts = np.asarray(counts, dtype=np.int64).ravel()
    indices = np.asarray(indices, dtype=np.int64).ravel()
    if counts.size and counts.min() < 3:
        bad = int(np.flatnonzero(counts < 3)[0])
        raise FormatError(path, f"face {bad}: expected at least 3 corners, got {int(counts[bad])}")
    if int(counts.sum()) != indices.size:
        raise FormatError(path, f"faces: corner counts add up to {int(counts.sum())} but {indices.size} indices came")
    if counts.size and np.all(counts == 3):
        return indices.reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = counts - 2
    first = np.repeat(starts, ntri)
    # position of the triangle within its polygon: 0 .. ntri-1
    local = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    F = np.stack([indices[first], indices[first + local + 1], indices[first + local + 2]], axis=1)
    if warn and np.any(counts > 3):
        n_poly = int(np.count_nonzero(counts > 3))
        warnings.warn(
            f"{path}: {n_poly} polygon(s) with more than 3 corners fan-triangulated into {F.shape[0]} triangles",
            MeshWarning,
            stacklevel=3,
        )
    return F


def reverse_polygons(counts, indices, path) -> np.ndarray:
    """Flat polygon indices with each polygon's corners in reverse order (clockwise <-> counter-clockwise).

    Raises
    ------
    FormatError
        A polygon with fewer than 3 corners, or counts that do not add up to the indices.
    """
    counts = np.asarray(counts, np.int64).ravel()
    idx = np.asarray(indices, np.int64).ravel()
    if counts.size == 0 or counts.min() < 3 or int(counts.sum()) != idx.size:
        raise FormatError(path, f"faces: {counts.size} polygon corner counts (sum {int(counts.sum())}) do not fit {idx.size} indices")
    starts = np.repeat(np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    within = np.arange(idx.size) - starts
    return idx[starts + np.repeat(counts, counts) - 1 - within]


def resolve_faces(faces, path, n_points: int, companion_exts=(".obj",)):
    """Faces for a point cache: from ``faces=`` or from the mesh file of the same stem beside it.

    Parameters
    ----------
    faces : None, str, Path, (m, 3) array_like or MeshSequence
    path : Path
        The point cache being read.
    n_points : int
        Points per frame in the cache; the face source must have as many vertices.

    Returns
    -------
    F : (m, 3) int64
    groups : dict
        Groups of a MeshSequence face source (else empty).
    """
    source = None
    if faces is None:
        for ext in companion_exts:
            cand = path.with_suffix(ext)
            if cand.exists():
                source = cand
                break
        if source is None:
            raise FormatError(
                path,
                f"no faces: expected {path.with_suffix(companion_exts[0]).name} beside it, "
                "or pass faces= (an OBJ path, an (m, 3) array or a MeshSequence) / --faces",
            )
        faces = source
    if isinstance(faces, MeshSequence):
        if faces.n_vertices != n_points:
            raise FormatError(path, f"{n_points} points per frame but the faces= sequence has {faces.n_vertices} vertices")
        return faces.faces, dict(faces.groups)
    if isinstance(faces, (str, Path)):
        from . import load as _load

        fpath = Path(faces)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshWarning)
            mesh = _load(fpath)
        if mesh.n_vertices != n_points:
            raise FormatError(path, f"{n_points} points per frame but {fpath} has {mesh.n_vertices} vertices")
        return mesh.faces, dict(mesh.groups)
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3:
        raise UsageError(f"faces: expected an (m, 3) array, a mesh file path or a MeshSequence, got shape {F.shape}")
    return F, {}


def require(module: str, ext: str, extra: str, package: str, verb: str = "reading"):
    """Import an optional dependency or raise UsageError with the install command."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise UsageError(f"{verb} {ext} needs {package}: pip install 'meshseq[{extra}]'") from None


def float32_frames(seq: MeshSequence, path) -> np.ndarray:
    """The frames as float32, refusing values that float32 cannot hold."""
    big = float(np.abs(seq.vertices).max())
    if big > float(np.finfo(np.float32).max):
        raise UsageError(f"{path}: coordinate {big:g} does not fit in float32")
    return np.ascontiguousarray(seq.vertices, dtype=np.float32)
