"""Frames on demand from files, and writers that append chunks of frames (what :mod:`meshseq.streaming` offers).

A *frame writer* (:func:`open_writer`) appends chunks of frames to a zarr store, a PC2 / MDD
cache, an OBJ sequence, an Alembic archive or a USD file with value clips; the output appears (atomically) when the writer is closed, so a
sequence can be written without ever holding it.  :func:`open_sequence` opens a sequence as a
:class:`~meshseq.core.lazy.LazySequence`.  Details: ``docs/scale.md``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..core.errors import UsageError
from ..core.lazy import LazySequence, as_frames
from . import alembic, obj, pointcache, usd, zarr_store
from ._common import write_chunks
from ._formats import format_for
from ._load import load

__all__ = ["STREAM_FORMATS", "open_sequence", "open_writer", "stream_copy"]


def open_sequence(path, faces=None, fps: float | None = None) -> LazySequence:
    """Open a sequence without reading its frames: zarr, PC2, MDD, OBJ sequences, Alembic and USD read frames on demand.

    Other formats are read whole (by :func:`meshseq.load`) and wrapped.

    Parameters
    ----------
    path : str or Path
    faces, fps
        As for :func:`meshseq.load`.
    """
    s = os.fspath(path)
    fmt = format_for(s)
    if fmt.name == "zarr":
        return zarr_store.read_zarr(s, faces=faces, fps=fps)
    if fmt.name in ("pc2", "mdd"):
        return getattr(pointcache, f"open_{fmt.name}")(s, faces=faces, fps=fps)
    if fmt.name == "obj-sequence":
        return obj.open_obj_sequence(s, faces=faces, fps=fps)
    if fmt.name == "abc":
        return alembic.open_abc(s, fps=fps)
    if fmt.name == "usd":
        return usd.open_usd(s, fps=fps)
    return as_frames(load(s, faces=faces, fps=fps))


#: formats with an appending writer (``open_writer``)
STREAM_FORMATS = ("zarr", "pc2", "mdd", "obj-sequence", "abc", "usd")


def open_writer(path, like, n_frames: int, **options):
    """An appending frame writer for ``path`` (zarr, PC2, MDD, OBJ sequence, Alembic, USD): ``append(V)`` chunks, then ``close()``.

    Parameters
    ----------
    path : str or Path
    like : MeshSequence or LazySequence
        Gives faces, fps, name, groups, up, units, start frame and UVs (its frames are not read).
    n_frames : int
        How many frames will be appended (``close`` refuses another count).
    **options
        ``overwrite``, ``inputs``, ``overwrite_hint`` as for :func:`meshseq.save`, and per format
        ``chunk_frames`` (zarr), ``precision``/``start`` (OBJ sequence), ``write_obj``/``sidecar`` (PC2/MDD).

    Returns
    -------
    A writer usable as a context manager (closed on success, abandoned on error: no output).
    """
    fmt = format_for(path, writing=True)
    if fmt.name == "zarr":
        return zarr_store.ZarrWriter(path, like, n_frames, **options)
    if fmt.name in ("pc2", "mdd"):
        return pointcache.CacheWriter(path, like, n_frames, kind=fmt.name, **options)
    if fmt.name == "obj-sequence":
        return obj.ObjSequenceWriter(path, like, n_frames, **options)
    if fmt.name == "abc":
        return alembic.AbcWriter(path, like, n_frames, **options)
    if fmt.name == "usd":
        return usd.UsdWriter(path, like, n_frames, **options)
    raise UsageError(f"{path}: no appending writer for {fmt.name}; expected one of .zarr .pc2 .mdd .abc .usd[a|c] "
                     "or an OBJ sequence")


def stream_copy(seq, path, chunk_frames: int | None = None, progress=None, **options) -> list[Path]:
    """Write ``seq`` (eager or lazy) to ``path`` chunk by chunk through :func:`open_writer`.

    ``progress(n)`` is called after each chunk with the frames written in it.
    """
    lazy = as_frames(seq)
    if format_for(path, writing=True).name == "zarr":
        options["chunk_frames"] = chunk_frames
    return write_chunks(open_writer(path, lazy, lazy.n_frames, **options), lazy, chunk_frames, progress)
