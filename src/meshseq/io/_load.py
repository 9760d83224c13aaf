"""``load``: the reader chosen by the path's format (every format, point caches included)."""

from __future__ import annotations

import inspect
import os
from pathlib import Path

import numpy as np

from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence
from . import pointcache
from ._common import native_errors
from ._formats import OBJ_SEQUENCE, Format, format_for
from ._meshfile import MODULES as _BASE_MODULES
from ._meshfile import function

__all__ = ["load", "reader", "writer", "check_options"]

#: every format module, by the name the format table uses
MODULES = {**_BASE_MODULES, "pointcache": pointcache}


def reader(fmt: Format):
    """The reading function of ``fmt``."""
    return function(fmt.reader, MODULES)


def writer(fmt: Format):
    """The writing function of ``fmt``."""
    return function(fmt.writer, MODULES)


def check_options(func, options: dict, path, fixed: tuple[str, ...]) -> None:
    params = inspect.signature(func).parameters
    allowed = [p for p in params if p not in fixed and params[p].kind is not inspect.Parameter.VAR_KEYWORD]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise UsageError(
            f"{path}: unknown option(s) {', '.join(unknown)} for this format; expected {', '.join(allowed) or 'none'}"
        )


def load(path, faces=None, fps: float | None = None, **options) -> MeshSequence:
    """Read a mesh sequence; the format is chosen by the extension.

    Parameters
    ----------
    path : str or Path
        A file, a folder of ``.obj`` files, a glob (``frames/*.obj``) or a
        printf pattern (``frame_%04d.obj``).
    faces : None, str, Path, (m, 3) array_like or MeshSequence
        Triangles for point caches (PC2, MDD); default: the OBJ of the same
        stem beside the cache.
    fps : float, optional
        Frames per second, overriding what the file says (default 30 where it
        says nothing).
    **options
        Format options: ``prim=`` (USD), ``local=`` (USD, Alembic).

    Returns
    -------
    MeshSequence

    Raises
    ------
    UsageError
        Unknown extension or option, bad ``fps``, missing optional dependency.
    FormatError
        The file is missing, malformed or inconsistent.
    """
    if fps is not None:
        try:
            ok = np.isfinite(float(fps)) and float(fps) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise UsageError(f"fps: expected a positive number, got {fps!r}")
        fps = float(fps)
    s = os.fspath(path)
    fmt = format_for(s)
    if fmt is not OBJ_SEQUENCE and fmt.name != "zarr" and not Path(s).is_file():
        raise FormatError(s, "no such file" if not Path(s).exists() else "expected a file, got a folder")
    func = reader(fmt)
    check_options(func, options, s, ("path", "spec", "faces", "fps"))
    with native_errors(s, "reading"):
        return func(s, faces=faces, fps=fps, **options)
