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

from .._fileutil import atomic_path, check_output, remove_on_commit
from ..errors import FormatError
from ..sequence import UP_AXES, MeshSequence, MeshWarning
from ._common import DEFAULT_FPS, OVERWRITE_HINT, finish, float32_frames, resolve_faces

__all__ = ["read_pc2", "write_pc2", "save_pc2", "read_mdd", "write_mdd", "save_mdd", "PC2_MAGIC"]

PC2_MAGIC = b"POINTCACHE2\0"
_PC2_HEADER = struct.Struct("<12siiffi")
_MDD_HEADER = struct.Struct(">ii")
#: relative spread of MDD frame times accepted as uniform
_UNIFORM_RTOL = 1e-3


def _pc2_arrays(data: bytes, path):
    if len(data) < _PC2_HEADER.size:
        raise FormatError(path, f"PC2 header needs {_PC2_HEADER.size} bytes, file has {len(data)}")
    magic, version, points, start, rate, samples = _PC2_HEADER.unpack_from(data)
    if magic != PC2_MAGIC:
        raise FormatError(path, f"expected the PC2 magic {PC2_MAGIC!r}, got {magic!r}")
    if version != 1:
        raise FormatError(path, f"expected PC2 version 1, got {version}")
    if points <= 0 or samples <= 0:
        raise FormatError(path, f"expected positive counts, header says {points} points and {samples} samples")
    expected = _PC2_HEADER.size + 12 * points * samples
    if len(data) != expected:
        raise FormatError(
            path,
            f"header says {samples} samples x {points} points = {expected} bytes, file has {len(data)}"
            + (" (truncated)" if len(data) < expected else ""),
        )
    Vs = np.frombuffer(data, "<f4", offset=_PC2_HEADER.size).reshape(samples, points, 3)
    return Vs, {"start": start, "rate": rate}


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
                attrs["up"] = str(meta["up"])
                if attrs["up"] not in UP_AXES:
                    raise ValueError
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise FormatError(side, f"expected JSON with a positive number 'fps' (and 'up' one of {' '.join(UP_AXES)})") from None
    # one sample every `rate` scene frames: the sequence runs at scene fps / rate
    file_fps = (scene_fps if scene_fps is not None else DEFAULT_FPS) / rate if (scene_fps is not None or rate != 1) else None
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, groups=groups, start_frame=start, **attrs)


def _mdd_arrays(data: bytes, path):
    if len(data) < _MDD_HEADER.size:
        raise FormatError(path, f"MDD header needs {_MDD_HEADER.size} bytes, file has {len(data)}")
    frames, points = _MDD_HEADER.unpack_from(data)
    if frames <= 0 or points <= 0:
        raise FormatError(path, f"expected positive counts, header says {frames} frames and {points} points")
    expected = _MDD_HEADER.size + 4 * frames + 12 * frames * points
    if len(data) != expected:
        raise FormatError(
            path,
            f"header says {frames} frames x {points} points = {expected} bytes, file has {len(data)}"
            + (" (truncated)" if len(data) < expected else ""),
        )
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
    from .obj import write_obj as _write_obj

    obj = path.with_suffix(".obj")
    if obj.is_file() and _same_topology(obj, seq):
        return []  # keep it: it already gives these faces (and may carry UVs, normals, materials)
    check_output(obj, overwrite, inputs, overwrite_hint)
    _write_obj(obj, seq.vertices[0], seq.faces, uvs=seq.uvs, groups=seq.groups)  # groups come back as handles
    return [obj]


def _same_topology(obj: Path, seq) -> bool:
    from ..errors import MeshseqError
    from .obj import parse_obj

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MeshWarning)
            V, F, _ = parse_obj(obj.read_bytes(), obj, warn=False)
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

