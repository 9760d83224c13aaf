"""Sequences whose frames are read on demand (the core of :mod:`meshseq.streaming`, below io).

A :class:`LazySequence` carries what a :class:`~meshseq.sequence.MeshSequence` carries (faces,
fps, name, groups, up, units, start frame, UVs) but no positions: it holds a *frame source*
(any object with ``n_frames``, ``n_vertices``, ``dtype`` and ``read(a, b) -> (b - a, n, 3)``) and
reads frames when asked, in the source's own dtype (float32 stays float32).  ``.vertices`` /
:meth:`LazySequence.to_memory` give the eager float64 sequence, so code written for
``MeshSequence`` still works on a sequence that fits in memory.

The frame writers and ``open_sequence`` are in :mod:`meshseq.io.stream` (they know the formats);
:mod:`meshseq.streaming` gathers both.  Details: ``docs/scale.md``.

>>> import numpy as np, meshseq
>>> seq = meshseq.datasets.load("twist_bar", frames=8)
>>> lazy = LazySequence(ArrayFrames(seq.vertices.astype(np.float32)), seq.faces, fps=seq.fps)
>>> lazy.n_frames, lazy.read(2, 5).shape, lazy.read(2, 5).dtype
(8, (3, 834, 3), dtype('float32'))
>>> [a for a, V in lazy.chunks(3)]
[0, 3, 6]
"""

from __future__ import annotations

from typing import Iterator, Protocol

import numpy as np

from .errors import FormatError, UsageError
from .sequence import (
    MeshSequence,
    boundary_loops,
    connected_components,
    coordinate_bounds,
    degenerate_faces,
    summary_dict,
    validate_attributes,
    validate_faces,
    validate_groups,
)

__all__ = [
    "FrameSource",
    "ArrayFrames",
    "LazySequence",
    "as_frames",
    "chunk_frames_for",
    "DEFAULT_CHUNK_FRAMES",
]

#: frames per chunk when neither the source nor the caller says
DEFAULT_CHUNK_FRAMES = 32
#: bytes of float32 positions a chunk aims at when frames are chosen automatically (``chunk_frames_for``)
CHUNK_BYTES = 32 * 2**20


def chunk_frames_for(n_vertices: int, itemsize: int = 4, target_bytes: int = CHUNK_BYTES) -> int:
    """Frames per chunk so that a chunk of positions is about ``target_bytes`` (at least 1, at most 256)."""
    return int(max(1, min(256, target_bytes // max(1, n_vertices * 3 * itemsize))))


class FrameSource(Protocol):
    """Where a :class:`LazySequence` reads its frames."""

    n_frames: int
    n_vertices: int
    dtype: np.dtype
    chunk_frames: int

    def read(self, a: int, b: int) -> np.ndarray:  # (b - a, n, 3), 0 <= a < b <= n_frames
        ...


class ArrayFrames:
    """A frame source over an array already in memory (or a ``np.memmap``)."""

    def __init__(self, Vs, chunk_frames: int | None = None):
        self.array = Vs
        self.n_frames, self.n_vertices = int(Vs.shape[0]), int(Vs.shape[1])
        self.dtype = np.dtype(Vs.dtype).newbyteorder("=")  # a big-endian memmap (MDD) reads as native floats
        self.chunk_frames = int(chunk_frames or chunk_frames_for(self.n_vertices, self.dtype.itemsize))

    def read(self, a: int, b: int) -> np.ndarray:
        return np.array(self.array[a:b], dtype=self.dtype)


class _Range:
    """Frames ``start, start + step, ...`` (``count`` of them) of another source."""

    def __init__(self, base, start: int, count: int, step: int = 1):
        self.base, self.start, self.step = base, int(start), int(step)
        self.n_frames, self.n_vertices, self.dtype = int(count), base.n_vertices, base.dtype
        self.chunk_frames = base.chunk_frames

    def read(self, a: int, b: int) -> np.ndarray:
        s = self.start + a * self.step
        if self.step == 1:
            return self.base.read(s, s + (b - a))
        e = self.start + (b - 1) * self.step + 1
        return self.base.read(s, e)[:: self.step]


def _finite_check(V: np.ndarray, where: str, first: int) -> None:
    if not np.all(np.isfinite(V)):
        t, i = np.argwhere(~np.isfinite(V).all(axis=2))[0]
        raise FormatError(where, f"vertices: expected finite values, got NaN or inf at frame {first + int(t)}, vertex {int(i)}")


class LazySequence:
    """A mesh sequence whose frames are read on demand from a :class:`FrameSource`.

    Parameters
    ----------
    source : FrameSource
    faces : (m, 3) array_like of int
    fps, name, groups, up, meters_per_unit, start_frame, uvs
        As for :class:`~meshseq.sequence.MeshSequence` (checked the same way).
    check_finite : bool
        Refuse a chunk holding NaN or inf when it is read (a :class:`~meshseq.errors.FormatError`
        naming the frame); the whole sequence is never scanned up front.
    """

    is_lazy = True
    normals = None

    def __init__(self, source, faces, fps: float = 30.0, name: str | None = None, groups=None, up: str = "+Y",
                 meters_per_unit: float = 1.0, start_frame: float = 0.0, uvs=None, check_finite: bool = True,
                 _validated: bool = False):
        self.source = source
        self.name = name
        if _validated:
            self.faces, self.groups = faces, dict(groups or {})
        else:
            if source.n_frames < 1 or source.n_vertices < 1:
                raise UsageError(f"{name or 'sequence'}: expected at least one frame and one vertex")
            self.faces = validate_faces(faces, source.n_vertices, name)
            self.groups = validate_groups(groups, source.n_vertices, name)
        self.up, self.meters_per_unit, self.start_frame, self.uvs, _ = validate_attributes(
            up, meters_per_unit, start_frame, uvs, None, source.n_frames, self.faces.shape[0], source=name)
        fps_f = float(fps)
        if not np.isfinite(fps_f) or fps_f <= 0:
            raise UsageError(f"fps: expected a positive number, got {fps!r}")
        self.fps = fps_f
        self.check_finite = check_finite
        self._memory: MeshSequence | None = None
        self._bbox: tuple[np.ndarray, np.ndarray] | None = None

    # -- sizes -------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.source.n_frames)

    @property
    def n_vertices(self) -> int:
        return int(self.source.n_vertices)

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(self.source.dtype)

    @property
    def chunk_frames(self) -> int:
        return int(getattr(self.source, "chunk_frames", DEFAULT_CHUNK_FRAMES) or DEFAULT_CHUNK_FRAMES)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps

    # -- frames ------------------------------------------------------------
    def read(self, a: int = 0, b: int | None = None) -> np.ndarray:
        """Frames ``a`` to ``b`` (exclusive) as ``(b - a, n, 3)`` in the stored dtype."""
        T = self.n_frames
        b = T if b is None else int(b)
        a = int(a)
        if not 0 <= a < b <= T:
            raise UsageError(f"frames {a}:{b}: expected a range inside 0:{T}")
        V = self.source.read(a, b)
        if self.check_finite:
            _finite_check(V, self.name or "sequence", a)
        return V

    def frame(self, k: int) -> np.ndarray:
        """Positions of frame ``k``, ``(n, 3)`` in the stored dtype (negative indices count from the end)."""
        if not -self.n_frames <= k < self.n_frames:
            raise UsageError(f"frame {k} out of range for {self.n_frames} frames")
        k = k % self.n_frames
        return self.read(k, k + 1)[0]

    def chunks(self, size: int | None = None, start: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(first_frame, frames)`` chunk after chunk (``size`` frames; default the source's chunk)."""
        size = int(size or self.chunk_frames)
        if size < 1:
            raise UsageError(f"chunk size: expected a positive number of frames, got {size}")
        for a in range(int(start), self.n_frames, size):
            yield a, self.read(a, min(a + size, self.n_frames))

    def __getitem__(self, key) -> "LazySequence":
        T = self.n_frames
        if isinstance(key, (int, np.integer)):
            k = int(key)
            if not -T <= k < T:
                raise UsageError(f"frame {k} out of range for {T} frames")
            key = slice(k % T, k % T + 1)
        if not isinstance(key, slice):
            raise UsageError("a lazy sequence is sliced by a frame or a range (seq[a:b:s]), not by a list")
        idx = range(T)[key]
        if len(idx) == 0:
            raise UsageError(f"frames {key}: selects no frame of {T}")
        if idx.step < 0:
            raise UsageError("a lazy sequence is sliced forwards only")
        src = _Range(self.source, idx.start, len(idx), idx.step)
        return self._with(source=src, start_frame=self.start_frame + idx.start)

    def frames(self, spec: str | None) -> "LazySequence":
        """Slice by a frame range ``"a:b"`` as :meth:`MeshSequence.frames` does."""
        return MeshSequence.frames(self, spec)

    def _with(self, **changes) -> "LazySequence":
        kw = dict(source=self.source, faces=self.faces, fps=self.fps, name=self.name, groups=self.groups, up=self.up,
                  meters_per_unit=self.meters_per_unit, start_frame=self.start_frame, uvs=self.uvs,
                  check_finite=self.check_finite)
        kw.update(changes)
        return LazySequence(**kw, _validated=True)

    def replace(self, **changes):
        """A copy with some fields replaced; new ``vertices`` or ``faces`` give an eager MeshSequence."""
        if "vertices" in changes or "faces" in changes or "normals" in changes:
            return self.to_memory().replace(**changes)
        if "groups" in changes:
            changes["groups"] = validate_groups(changes["groups"], self.n_vertices, self.name)
        return self._with(**changes)  # uvs / up are validated again by the constructor's attribute check

    def to_memory(self) -> MeshSequence:
        """Every frame read into an eager float64 :class:`MeshSequence` (kept for later calls)."""
        if self._memory is None:
            Vs = np.empty((self.n_frames, self.n_vertices, 3))
            for a, V in self.chunks():
                Vs[a : a + V.shape[0]] = V
            self._memory = MeshSequence(Vs, self.faces, fps=self.fps, name=self.name, groups=self.groups, up=self.up,
                                        meters_per_unit=self.meters_per_unit, start_frame=self.start_frame,
                                        uvs=self.uvs, _validated=True)
        return self._memory

    @property
    def vertices(self) -> np.ndarray:
        """All frames as ``(T, n, 3)`` float64 -- reads everything; use :meth:`read` / :meth:`chunks` for big ones."""
        return self.to_memory().vertices

    # -- derived (streamed: one chunk at a time) ---------------------------
    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` over every frame: one pass over the chunks, kept (``diagonal`` and repeated reads reuse it)."""
        if self._bbox is None:
            lo = np.full(3, np.inf)
            hi = np.full(3, -np.inf)
            for _, V in self.chunks():
                vlo, vhi = coordinate_bounds(V)
                lo, hi = np.minimum(lo, vlo), np.maximum(hi, vhi)
            self._bbox = (lo.astype(np.float64), hi.astype(np.float64))
        lo, hi = self._bbox
        return lo.copy(), hi.copy()

    @property
    def diagonal(self) -> float:
        lo, hi = self.bbox
        return float(np.linalg.norm(hi - lo))

    def summary(self) -> dict:
        """What :meth:`MeshSequence.summary` gives, computed one chunk at a time."""
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        deg0 = None
        deg_any = np.zeros(self.n_faces, bool)
        for a, V in self.chunks():
            V = np.asarray(V, np.float64)
            vlo, vhi = coordinate_bounds(V)
            lo, hi = np.minimum(lo, vlo), np.maximum(hi, vhi)
            d = degenerate_faces(V, self.faces)
            if a == 0:
                deg0 = d[0]
            deg_any |= d.any(axis=0)
        out = summary_dict(self, lo, hi, deg0, deg_any,
                           connected_components(self.faces, self.n_vertices, only_used=True)[0],
                           boundary_loops(self.faces))
        out["normals"] = False
        out["stored_dtype"] = str(self.dtype)
        return out

    def group_summary(self, frame: int = 0) -> dict:
        """:meth:`MeshSequence.group_summary` (reads that one frame)."""
        return MeshSequence.group_summary(self, frame)

    def __repr__(self) -> str:
        nm = f" {self.name!r}" if self.name else ""
        return (f"<LazySequence{nm}: {self.n_frames} frames, {self.n_vertices} vertices, {self.n_faces} faces, "
                f"{self.fps:g} fps, {self.dtype}>")


def as_frames(seq) -> LazySequence:
    """A :class:`LazySequence` view of ``seq`` (a MeshSequence's frames are not copied)."""
    if isinstance(seq, LazySequence):
        return seq
    if not isinstance(seq, MeshSequence):
        raise UsageError(f"expected a MeshSequence or LazySequence, got {type(seq).__name__}")
    return LazySequence(ArrayFrames(seq.vertices), seq.faces, fps=seq.fps, name=seq.name, groups=seq.groups,
                        up=seq.up, meters_per_unit=seq.meters_per_unit, start_frame=seq.start_frame, uvs=seq.uvs,
                        check_finite=False, _validated=True)
