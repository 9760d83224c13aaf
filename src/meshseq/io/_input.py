"""``load_input``: what a command or the studio reads -- a path, ``-`` (stdin) or a built-in sequence name."""

from __future__ import annotations

import sys
import tempfile
import warnings
from pathlib import Path

from ..core.errors import MeshseqError, UsageError
from ..core.sequence import MeshWarning
from ._load import load

__all__ = ["load_input", "PIPE_FORMATS", "POINT_CACHE_EXTS"]

#: the extensions whose faces come from elsewhere (``faces=`` / ``--faces``)
POINT_CACHE_EXTS = (".pc2", ".mdd")

#: formats that can come through a pipe (``-``): one self-contained file, told apart by its first bytes
PIPE_FORMATS = ("npz", "pc2", "mdd")


def _sniff(data: bytes) -> str:
    """The format of a stream read from stdin: NPZ (a zip), PC2 (its magic) or else MDD."""
    if data[:4] == b"PK\x03\x04":
        return "npz"
    if data[:12] == b"POINTCACHE2\0":
        return "pc2"
    return "mdd"


def _read_stdin(stdin, faces, fps):
    """A sequence piped in (NPZ, PC2 or MDD, told apart by their first bytes)."""
    stdin = sys.stdin if stdin is None else stdin
    if stdin is None or stdin.isatty():
        raise UsageError("-: expected a sequence piped in on stdin (NPZ, PC2 or MDD), got a terminal")
    data = getattr(stdin, "buffer", stdin).read()
    if not data:
        raise UsageError("-: expected a sequence on stdin (NPZ, PC2 or MDD), got nothing")
    fmt = _sniff(data)
    if fmt != "npz" and faces is None:
        raise UsageError(f"-: a {fmt.upper()} point cache on stdin needs --faces MESH (the triangles)")
    with tempfile.TemporaryDirectory(prefix="meshseq-stdin-") as d:
        tmp = Path(d) / f"stdin.{fmt}"
        tmp.write_bytes(data)
        try:
            seq = load(tmp, faces=faces if fmt != "npz" else None, fps=fps)
        except MeshseqError as e:
            raise UsageError(f"-: {fmt} on stdin: {str(e).split(': ', 1)[-1]}") from None
    return seq


def _is_point_cache(path: str) -> bool:
    return Path(path).suffix.lower() in POINT_CACHE_EXTS


def load_input(source, faces=None, fps: float | None = None, *, up: str | None = None, collect: list | None = None,
               strict: bool = True, lazy: bool = False, builtins=None, stdin=None):
    """Read the sequence a command (or the studio) is given.

    Parameters
    ----------
    source : str or Path
        A file, folder, glob or pattern (:func:`meshseq.io.load`); ``-`` reads NPZ, PC2 or MDD from
        ``stdin`` (default ``sys.stdin``; a point cache then needs ``faces``); with ``builtins`` (a
        registry with ``names()`` and ``load(name)``, such as :mod:`meshseq.datasets`, which sits
        beside io and is not imported here), a built-in sequence name where no file of that name exists.
    faces : path, (m, 3) array or MeshSequence, optional
        The triangles of a point cache (``--faces``); ``strict`` refuses it for a format that has its own.
    fps : float, optional
        Overrides what the file says.
    up : str, optional
        Replaces the up axis the file gives (``--up``).
    collect : list, optional
        Receives the MeshWarning messages (else they are warned as usual).
    lazy : bool
        Keep a sequence read on demand (``.zarr``) lazy; by default it is read whole.

    Returns
    -------
    MeshSequence (or LazySequence with ``lazy``)

    Raises
    ------
    UsageError
        ``-`` on a terminal or empty, a point cache on stdin without ``faces``, ``faces`` for a
        format with faces of its own (``strict``), a bad ``up`` or ``fps``.
    FormatError
        The file is missing or malformed.
    """
    text = str(source)
    if builtins is not None and not Path(text).exists() and text in builtins.names():
        seq = builtins.load(text)
        if fps:
            seq = seq.replace(fps=float(fps))
    elif text == "-":
        seq = _read_stdin(stdin, faces, fps)
    else:
        face_arg = faces if _is_point_cache(text) else None
        if strict and faces is not None and face_arg is None:
            raise UsageError(f"--faces: only for .pc2/.mdd point caches, but {text} carries its own faces")
        if collect is None:
            seq = load(text, faces=face_arg, fps=fps)
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", MeshWarning)
                seq = load(text, faces=face_arg, fps=fps)
            for w in caught:
                if issubclass(w.category, MeshWarning):
                    collect.append(str(w.message))
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if not lazy and getattr(seq, "is_lazy", False):
        seq = seq.to_memory()
    return seq if up is None else seq.replace(up=up)
