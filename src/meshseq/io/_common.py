"""Helpers shared by the format modules: finishing a read, polygons, outputs, appending writers.

Outputs are checked with :func:`meshseq._fileutil.check_output` (the one check, shared with the
command line); the writers pass ``overwrite_hint`` on so that a command can word it its way.
"""

from __future__ import annotations

import contextlib
import importlib
import warnings
from pathlib import Path

import numpy as np

from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence, MeshWarning, validate_groups, validate_mesh

__all__ = [
    "DEFAULT_FPS",
    "finish",
    "fan_triangulate",
    "AppendingWriter",
    "write_chunks",
    "native_errors",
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


def require(module: str, ext: str, extra: str, package: str, verb: str = "reading"):
    """Import an optional dependency or raise UsageError with the install command."""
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


class AppendingWriter:
    """What the appending writers share: the frame checks of ``append``, the count check of ``close``, and
    use as a context manager (closed on success, :meth:`abort` on error: no output).

    A subclass sets ``where`` (for messages), ``n_frames``, ``n_vertices`` and implements ``append``,
    ``close`` and ``abort``; ``frames_written`` counts the frames given so far.
    """

    where: str
    n_frames: int
    n_vertices: int
    _given: int = 0
    float32: bool = True

    @property
    def frames_written(self) -> int:
        return self._given

    def _frames(self, V) -> np.ndarray:
        """``V`` as ``(k, n, 3)``, refused when of another shape, beyond the announced count, not finite or
        (for a float32 target) too big for float32; counted as given."""
        V = np.asarray(V)
        if V.ndim == 2:
            V = V[None]
        if V.ndim != 3 or V.shape[1:] != (self.n_vertices, 3):
            raise UsageError(f"{self.where}: expected frames of shape (k, {self.n_vertices}, 3), got {V.shape}")
        if self._given + V.shape[0] > self.n_frames:
            raise UsageError(f"{self.where}: more than the {self.n_frames} frames announced")
        if V.size and not np.all(np.isfinite(V)):
            raise UsageError(f"{self.where}: frames {self._given}+ hold NaN or inf")
        if self.float32 and V.size and float(np.abs(V).max()) > float(np.finfo(np.float32).max):
            raise UsageError(f"{self.where}: a coordinate does not fit in float32")
        self._given += V.shape[0]
        return V

    def _check_count(self) -> None:
        if self._given != self.n_frames:
            self.abort()
            raise UsageError(f"{self.where}: {self._given} frames written, {self.n_frames} announced")

    def abort(self) -> None:  # pragma: no cover - every writer has its own
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


def write_chunks(writer, lazy, chunk_frames: int | None = None, progress=None):
    """Append every frame of ``lazy`` (a :class:`~meshseq.core.lazy.LazySequence`) to ``writer`` chunk by
    chunk and close it (abandoned on error); ``progress(n)`` after each chunk.  Returns ``writer.files``."""
    T = lazy.n_frames
    with writer as w:
        size = int(chunk_frames or getattr(w, "chunk_frames", None) or lazy.chunk_frames)
        for a in range(0, T, size):
            V = lazy.read(a, min(a + size, T))
            w.append(V)
            k = V.shape[0]
            del V  # one chunk alive at a time: the next one is read after this one is gone
            if progress is not None:
                progress(k)
    return w.files


@contextlib.contextmanager
def native_errors(path: str, verb: str):
    """A C++ library's exception (USD's ``Tf.ErrorException``, Alembic's) as one FormatError line."""
    try:
        yield
    except RuntimeError as e:
        if type(e).__module__.split(".")[0] in ("meshseq", "builtins"):
            raise
        text = " ".join(str(e).split())
        for known in ("File too large", "No space left on device", "Permission denied", "Read-only file system"):
            if known in text:
                text = known
                break
        raise FormatError(path, f"{verb} failed in {type(e).__module__.split('.')[0]}: "
                                f"{text[:160] or type(e).__name__}") from None
