"""Mesh files as the faces of a point cache: every format but the point caches, read by :func:`load_mesh`.

The readers and writers of those formats are tabled here (``MODULES``); :mod:`meshseq.io._load` adds
the point caches, which read their faces through :func:`resolve_faces`.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence, MeshWarning
from . import alembic, gltf, npz, obj, off, ply, usd, zarr_store
from ._common import native_errors
from ._formats import OBJ_SEQUENCE, POINT_CACHES, Format, format_for

__all__ = ["MODULES", "function", "load_mesh", "resolve_faces"]

#: the format modules that need no faces from elsewhere, by the name the format table uses
MODULES = {"alembic": alembic, "gltf": gltf, "npz": npz, "obj": obj, "off": off, "ply": ply, "usd": usd,
           "zarr_store": zarr_store}


def function(spec: str, modules: dict = MODULES):
    """The function a format-table entry names (``"module:function"``)."""
    mod, func = spec.split(":")
    return getattr(modules[mod], func)


def load_mesh(path) -> MeshSequence:
    """A mesh file (any format but a point cache) read for its faces, as :func:`meshseq.io.load` reads it."""
    s = os.fspath(path)
    fmt: Format = format_for(s)
    if fmt.name in POINT_CACHES:
        raise UsageError(f"faces: {s} is a point cache (no faces); expected a mesh file such as an .obj")
    if fmt is not OBJ_SEQUENCE and fmt.name != "zarr" and not Path(s).is_file():
        raise FormatError(s, "no such file" if not Path(s).exists() else "expected a file, got a folder")
    with native_errors(s, "reading"):
        return function(fmt.reader)(s, faces=None, fps=None)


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
        fpath = Path(faces)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshWarning)
            mesh = load_mesh(fpath)
        if mesh.n_vertices != n_points:
            raise FormatError(path, f"{n_points} points per frame but {fpath} has {mesh.n_vertices} vertices")
        return mesh.faces, dict(mesh.groups)
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3:
        raise UsageError(f"faces: expected an (m, 3) array, a mesh file path or a MeshSequence, got shape {F.shape}")
    return F, {}
