"""Point caches: PC2 (little endian) and MDD (big endian), positions only, float32.

Faces come from ``faces=`` (a mesh file, an ``(m, 3)`` array or a
MeshSequence) or from the OBJ of the same stem beside the cache
(``crane.pc2`` -> ``crane.obj``).  What is written is what Blender's Mesh Cache
modifier reads: frame ``k`` of the cache is frame ``k`` of the sequence, PC2
start frame 0 and sampling 1, MDD times ``k / fps``.

PC2 layout: ``b"POINTCACHE2\\0"``, int32 version (1), int32 points, float32
start frame, float32 sample rate, int32 samples, then ``samples * points * 3``
float32.  PC2 has no frame rate; it is 30 unless ``fps=`` or a sidecar
``<file>.pc2.json`` (``{"fps": 24}``, written by :func:`save_pc2`) says.

MDD layout: int32 frames, int32 points, ``frames`` float32 times (seconds),
then ``frames * points * 3`` float32, all big endian.  The frame rate is taken
from the (uniform) spacing of the times.
"""

from __future__ import annotations

import json
import struct
import warnings
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output, remove_on_commit
from ..core.axes import UP_AXES, known_up
from ..core.errors import FormatError, MeshseqError, UsageError
from ..core.lazy import ArrayFrames, LazySequence
from ..core.sequence import MeshSequence, MeshWarning
from . import obj as _obj
from ._common import DEFAULT_FPS, OVERWRITE_HINT, AppendingWriter, finish, float32_frames
from ._meshfile import resolve_faces

__all__ = ["read_pc2", "write_pc2", "save_pc2", "read_mdd", "write_mdd", "save_mdd", "PC2_MAGIC", "open_pc2",
           "open_mdd", "CacheWriter"]

PC2_MAGIC = b"POINTCACHE2\0"
_PC2_HEADER = struct.Struct("<12siiffi")
_MDD_HEADER = struct.Struct(">ii")
#: relative spread of MDD frame times accepted as uniform
_UNIFORM_RTOL = 1e-3


def _pc2_header(data: bytes, size: int, path):
    """Check a PC2 header against the file size; ``(points, samples, {"start", "rate"})``."""
    if size < _PC2_HEADER.size or len(data) < _PC2_HEADER.size:
        raise FormatError(path, f"PC2 header needs {_PC2_HEADER.size} bytes, file has {size}")
    magic, version, points, start, rate, samples = _PC2_HEADER.unpack_from(data)
    if magic != PC2_MAGIC:
        raise FormatError(path, f"expected the PC2 magic {PC2_MAGIC!r}, got {magic!r}")
    if version != 1:
        raise FormatError(path, f"expected PC2 version 1, got {version}")
    if points <= 0 or samples <= 0:
        raise FormatError(path, f"expected positive counts, header says {points} points and {samples} samples")
    expected = _PC2_HEADER.size + 12 * points * samples
    if size != expected:
        raise FormatError(
            path,
            f"header says {samples} samples x {points} points = {expected} bytes, file has {size}"
            + (" (truncated)" if size < expected else ""),
        )
    return points, samples, {"start": start, "rate": rate}


def _pc2_arrays(data: bytes, path):
    points, samples, head = _pc2_header(data, len(data), path)
    Vs = np.frombuffer(data, "<f4", offset=_PC2_HEADER.size).reshape(samples, points, 3)
    return Vs, head


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def read_pc2(path, faces=None, fps=None) -> MeshSequence:
    """Read a PC2 point cache (each sample is one frame).

    Raises
    ------
    FormatError
        Wrong magic or version, non-positive counts, a size that disagrees with
        the header, no faces found, or faces for another vertex count.
    """
    path = Path(path)
    Vs, head = _pc2_arrays(path.read_bytes(), path)
    F, groups = resolve_faces(faces, path, Vs.shape[1])
    file_fps, start, attrs = _pc2_meta(path, head)
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, groups=groups, start_frame=start, **attrs)


def _pc2_meta(path: Path, head: dict):
    """``(file fps or None, start frame, {"up": ...})`` from a PC2 header and its sidecar."""
    start, rate = float(head["start"]), float(head["rate"])
    if not (np.isfinite(start) and np.isfinite(rate) and rate > 0):
        raise FormatError(path, f"expected a finite start frame and a positive sample rate, header says {start:g} and {rate:g}")
    scene_fps, attrs = None, {}
    side = _sidecar(path)
    if side.exists():
        try:
            meta = json.loads(side.read_text())
            scene_fps = float(meta["fps"])
            if not np.isfinite(scene_fps) or scene_fps <= 0:
                raise ValueError
            if "up" in meta:
                attrs["up"] = known_up(meta["up"])
                if attrs["up"] is None:
                    raise ValueError
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise FormatError(side, f"expected JSON with a positive number 'fps' (and 'up' one of {' '.join(UP_AXES)})") from None
    # one sample every `rate` scene frames: the sequence runs at scene fps / rate
    file_fps = (scene_fps if scene_fps is not None else DEFAULT_FPS) / rate if (scene_fps is not None or rate != 1) else None
    return file_fps, start, attrs


def _mdd_header(data: bytes, size: int, path):
    """Check an MDD header against the file size; ``(frames, points)``."""
    if size < _MDD_HEADER.size or len(data) < _MDD_HEADER.size:
        raise FormatError(path, f"MDD header needs {_MDD_HEADER.size} bytes, file has {size}")
    frames, points = _MDD_HEADER.unpack_from(data)
    if frames <= 0 or points <= 0:
        raise FormatError(path, f"expected positive counts, header says {frames} frames and {points} points")
    expected = _MDD_HEADER.size + 4 * frames + 12 * frames * points
    if size != expected:
        raise FormatError(
            path,
            f"header says {frames} frames x {points} points = {expected} bytes, file has {size}"
            + (" (truncated)" if size < expected else ""),
        )
    return frames, points


def _mdd_arrays(data: bytes, path):
    frames, points = _mdd_header(data, len(data), path)
    times = np.frombuffer(data, ">f4", count=frames, offset=_MDD_HEADER.size).astype(np.float64)
    Vs = np.frombuffer(data, ">f4", offset=_MDD_HEADER.size + 4 * frames).reshape(frames, points, 3)
    return Vs, times


def _fps_from_times(times: np.ndarray, path):
    if times.size < 2 or not np.all(np.isfinite(times)):
        return None
    dt = np.diff(times)
    mean = float(dt.mean())
    if not mean > 0 or np.any(dt <= 0):
        warnings.warn(f"{path}: frame times do not increase; using 30 fps", MeshWarning, stacklevel=3)
        return None
    if np.max(np.abs(dt - mean)) > _UNIFORM_RTOL * mean:
        warnings.warn(f"{path}: frame times are not evenly spaced; using their mean spacing", MeshWarning, stacklevel=3)
    return float(f"{1.0 / mean:.6g}")


def read_mdd(path, faces=None, fps=None) -> MeshSequence:
    """Read an MDD point cache; fps comes from the frame times (``fps=`` wins).

    Raises
    ------
    FormatError
        Non-positive counts, a size that disagrees with the header, no faces
        found, or faces for another vertex count.
    """
    path = Path(path)
    Vs, times = _mdd_arrays(path.read_bytes(), path)
    F, groups = resolve_faces(faces, path, Vs.shape[1])
    file_fps = _fps_from_times(times, path) if fps is None else None
    rate = fps or file_fps or DEFAULT_FPS
    start = float(np.round(times[0] * rate, 6)) if np.isfinite(times[0]) else 0.0
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, groups=groups, start_frame=start)


# -- frame ranges without reading the whole cache ---------------------------
def _memmap(path: Path, dtype: str, offset: int, shape):
    return ArrayFrames(np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape))


def _lazy(frames, F, path: Path, fps, file_fps, groups, **attrs):
    return LazySequence(frames, F, fps=fps or file_fps or DEFAULT_FPS, name=path.stem, groups=groups, **attrs)


def open_pc2(path, faces=None, fps=None):
    """A PC2 cache as a :class:`~meshseq.streaming.LazySequence`: frames are read (memory-mapped) on demand.

    Same checks and attributes as :func:`read_pc2`, but no frame is read here.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    with open(path, "rb") as f:
        head_bytes = f.read(_PC2_HEADER.size)
    points, samples, head = _pc2_header(head_bytes, path.stat().st_size, path)
    F, groups = resolve_faces(faces, path, points)
    file_fps, start, attrs = _pc2_meta(path, head)
    frames = _memmap(path, "<f4", _PC2_HEADER.size, (samples, points, 3))
    return _lazy(frames, F, path, fps, file_fps, groups, start_frame=start, **attrs)


def open_mdd(path, faces=None, fps=None):
    """An MDD cache as a :class:`~meshseq.streaming.LazySequence` (memory-mapped; frames read on demand)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "no such file")
    with open(path, "rb") as f:
        head_bytes = f.read(_MDD_HEADER.size)
        frames_n, points = _mdd_header(head_bytes, path.stat().st_size, path)
        times = np.frombuffer(f.read(4 * frames_n), ">f4").astype(np.float64)
    F, groups = resolve_faces(faces, path, points)
    file_fps = _fps_from_times(times, path) if fps is None else None
    rate = fps or file_fps or DEFAULT_FPS
    start = float(np.round(times[0] * rate, 6)) if np.isfinite(times[0]) else 0.0
    frames = _memmap(path, ">f4", _MDD_HEADER.size + 4 * frames_n, (frames_n, points, 3))
    return _lazy(frames, F, path, fps, file_fps, groups, start_frame=start)


class CacheWriter(AppendingWriter):
    """Append frames to a new PC2 or MDD cache; the file appears on :meth:`close` (atomically).

    The frame count is announced up front (both headers hold it, and MDD's frame times come
    before the positions), so nothing but the current chunk is held.  Options as for
    :func:`save_pc2` / :func:`save_mdd`; the companion OBJ is frame 0.
    """

    def __init__(self, path, like, n_frames: int, kind: str = "pc2", overwrite: bool = True, inputs=(),
                 write_obj: bool = True, sidecar: bool = True, *, overwrite_hint: str = OVERWRITE_HINT):
        self.path, self.kind, self.like = Path(path), kind, like
        check_output(self.path, overwrite, inputs, overwrite_hint)
        self.n_frames, self.n_vertices, self.where = int(n_frames), int(like.n_vertices), str(self.path)
        if self.n_frames < 1:
            raise UsageError(f"{self.path}: expected at least one frame to write, got {self.n_frames}")
        self._companion_args = (write_obj, overwrite, inputs, overwrite_hint)
        self.sidecar = sidecar and kind == "pc2"
        self._ctx = atomic_path(self.path)
        tmp = self._ctx.__enter__()
        self._f = open(tmp, "wb")
        if kind == "pc2":
            self._dtype = "<f4"
            self._f.write(_PC2_HEADER.pack(PC2_MAGIC, 1, self.n_vertices, float(like.start_frame), 1.0, self.n_frames))
        else:
            self._dtype = ">f4"
            times = ((float(like.start_frame) + np.arange(self.n_frames)) / float(like.fps)).astype(">f4")
            self._f.write(_MDD_HEADER.pack(self.n_frames, self.n_vertices))
            self._f.write(times.tobytes())
        self._first = None
        self.files = [self.path]

    def append(self, V) -> None:
        V = self._frames(V)
        if self._first is None and V.shape[0]:
            self._first = np.array(V[0], np.float64)
        self._f.write(np.ascontiguousarray(V, dtype=self._dtype).tobytes())

    def close(self) -> list:
        self._check_count()
        self._f.close()
        like = self.like
        first = MeshSequence(self._first[None], like.faces, fps=like.fps, groups=like.groups, uvs=like.uvs, _validated=True)
        write_obj, overwrite, inputs, hint = self._companion_args
        try:
            out = _companion(first, self.path, write_obj, overwrite, inputs, hint)
        except BaseException:
            self.abort()
            raise
        self._ctx.__exit__(None, None, None)
        side = _sidecar(self.path)
        if self.sidecar:
            with atomic_path(side) as tmp:
                tmp.write_text(json.dumps({"fps": float(like.fps), "up": like.up}) + "\n")
            out.append(side)
        elif self.kind == "pc2" and side.exists():
            side.unlink()
        self.files = [self.path] + out
        return self.files

    def abort(self) -> None:
        if not self._f.closed:
            self._f.close()
        try:
            self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
        except RuntimeError:
            pass


def write_pc2(path, Vs, sidecar_fps: float | None = None, start: float = 0.0, up: str | None = None) -> None:
    """Write frames ``Vs (T, n, 3)`` as PC2 (start frame ``start``, sampling 1), atomically.

    ``sidecar_fps`` writes ``<file>.json`` with ``{"fps": ...}`` (and ``"up"`` when given);
    None removes a sidecar left by an earlier write.
    """
    Vs = np.ascontiguousarray(Vs, dtype="<f4")
    T, n = Vs.shape[:2]
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(_PC2_HEADER.pack(PC2_MAGIC, 1, n, float(start), 1.0, T))
            f.write(Vs.tobytes())
    side = _sidecar(Path(path))
    if sidecar_fps is not None:
        with atomic_path(side) as tmp:
            meta = {"fps": float(sidecar_fps)} | ({"up": up} if up is not None else {})
            tmp.write_text(json.dumps(meta) + "\n")
    elif side.exists():
        remove_on_commit(side)  # a sidecar of an earlier write would give the new cache a wrong fps


def write_mdd(path, Vs, fps: float, start: float = 0.0) -> None:
    """Write frames ``Vs (T, n, 3)`` as MDD with times ``(start + k) / fps``, atomically."""
    Vs = np.ascontiguousarray(Vs, dtype=">f4")
    T, n = Vs.shape[:2]
    times = ((float(start) + np.arange(T)) / float(fps)).astype(">f4")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(_MDD_HEADER.pack(T, n))
            f.write(times.tobytes())
            f.write(Vs.tobytes())


def _companion(seq, path: Path, write_obj: bool, overwrite: bool, inputs, overwrite_hint: str):
    if not write_obj:
        return []
    obj = path.with_suffix(".obj")
    if obj.is_file() and _same_topology(obj, seq):
        return []  # keep it: it already gives these faces (and may carry UVs, normals, materials)
    check_output(obj, overwrite, inputs, overwrite_hint)
    _obj.write_obj(obj, seq.vertices[0], seq.faces, uvs=seq.uvs, groups=seq.groups)  # groups come back as handles
    return [obj]


def _same_topology(obj: Path, seq) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshWarning)
            V, F, _ = _obj.parse_obj(obj.read_bytes(), obj, warn=False)
    except MeshseqError:
        return False
    return V.shape[0] == seq.n_vertices and F.shape == seq.faces.shape and bool(np.array_equal(F, seq.faces))


def save_pc2(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    write_obj: bool = True,
    sidecar: bool = True,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as PC2 plus (``write_obj``) the OBJ of frame 0 beside it and (``sidecar``) ``<file>.json`` with fps.

    An OBJ already beside the cache with exactly these faces is kept as it is.

    Returns
    -------
    list of Path
        The files written.
    """
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    Vs = float32_frames(seq, path)
    out = _companion(seq, path, write_obj, overwrite, inputs, overwrite_hint)
    write_pc2(path, Vs, sidecar_fps=seq.fps if sidecar else None, start=seq.start_frame, up=seq.up)
    return [path] + out + ([_sidecar(path)] if sidecar else [])


def save_mdd(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    write_obj: bool = True,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as MDD (times ``k / fps``) plus (``write_obj``) the OBJ of frame 0 beside it."""
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    Vs = float32_frames(seq, path)
    out = _companion(seq, path, write_obj, overwrite, inputs, overwrite_hint)
    write_mdd(path, Vs, seq.fps, start=seq.start_frame)
    return [path] + out

