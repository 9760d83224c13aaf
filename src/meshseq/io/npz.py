"""The native format: a numpy ``.npz`` archive (read with ``allow_pickle=False``).

Keys: ``vertices`` (T, n, 3) float (an (n, 3) array is one frame), ``faces``
(m, 3) int, optional ``fps`` (scalar), ``name`` (0-d string) and one
``group/<name>`` (k,) int array per entry of :attr:`MeshSequence.groups`;
optional ``up`` (string), ``meters_per_unit``, ``start_frame`` (numbers), ``uvs``
(m, 3, 2) and ``normals`` (T, m, 3, 3) face-corner arrays.
float32 vertices and int32 faces (as in the shared real data) are accepted;
what meshseq writes is float64 / int64, so the round trip is exact.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output
from ..core.errors import FormatError
from ..core.axes import UP_AXES, known_up
from ..core.sequence import MeshSequence
from ._common import OVERWRITE_HINT, finish

__all__ = ["read_npz", "save_npz"]

_GROUP = "group/"


def read_npz(path, faces=None, fps=None) -> MeshSequence:
    """Read a meshseq ``.npz``.

    Parameters
    ----------
    path : str or Path
    faces : (m, 3) array_like, optional
        Used when the archive has no ``faces`` key.
    fps : float, optional
        Overrides the archive's ``fps``.

    Raises
    ------
    FormatError
        Not an npz archive, a missing key, or a key with the wrong shape or type.
    """
    path = Path(path)
    _check_sizes(path)
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise FormatError(path, "expected an .npz archive, got a single .npy array")
        with z:
            arrays = {k: z[k] for k in z.files}
    except FormatError:
        raise
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, NotImplementedError,
            UnicodeDecodeError, RuntimeError, TypeError, IndexError, OverflowError, MemoryError) as e:  # fmt: skip
        raise FormatError(path, f"expected an .npz archive, could not read it ({type(e).__name__}: {str(e)[:80]})") from None
    if "vertices" not in arrays:
        raise FormatError(path, f"missing key 'vertices' (keys: {sorted(arrays)[:8]})")
    Vs = arrays["vertices"]
    if Vs.dtype.kind not in "fiu" or Vs.ndim not in (2, 3) or Vs.shape[-1] != 3:
        raise FormatError(path, f"key 'vertices': expected a (T, n, 3) float array, got shape {Vs.shape} dtype {Vs.dtype}")
    if "faces" in arrays:
        F = arrays["faces"]
        if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
            raise FormatError(path, f"key 'faces': expected an (m, 3) int array, got shape {F.shape} dtype {F.dtype}")
    elif faces is not None:
        F = faces.faces if isinstance(faces, MeshSequence) else np.asarray(faces)
    else:
        raise FormatError(path, "missing key 'faces' (or pass faces=)")
    file_fps = None
    if "fps" in arrays:
        a = arrays["fps"]
        if a.size != 1 or a.dtype.kind not in "fiu" or not np.isfinite(float(a.ravel()[0])) or float(a.ravel()[0]) <= 0:
            raise FormatError(path, f"key 'fps': expected one positive number, got {a.ravel()[:3].tolist()}")
        file_fps = float(a.ravel()[0])
    name = None
    if "name" in arrays:
        a = arrays["name"]
        if a.size != 1 or a.dtype.kind not in "US":
            raise FormatError(path, f"key 'name': expected one string, got dtype {a.dtype} shape {a.shape}")
        v = a.ravel()[0]
        name = v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)
    groups = {}
    for k, a in arrays.items():
        if k.startswith(_GROUP):
            if a.ndim != 1 or a.dtype.kind not in "iu" or a.size == 0:
                raise FormatError(path, f"key {k!r}: expected a non-empty 1-D int array of vertex ids, got shape {a.shape} dtype {a.dtype}")
            groups[k[len(_GROUP):]] = a
    Vs3 = Vs if Vs.ndim == 3 else Vs[None]
    if groups:
        n = Vs3.shape[1]
        for g, a in groups.items():
            if a.min() < 0 or a.max() >= n:
                raise FormatError(path, f"key 'group/{g}': vertex index out of range for {n} vertices")
    attrs = {}
    for k in ("up", "meters_per_unit", "start_frame"):
        if k in arrays:
            a = arrays[k]
            if a.size != 1 or a.dtype.kind not in ("US" if k == "up" else "fiu"):
                raise FormatError(path, f"key {k!r}: expected one {'string' if k == 'up' else 'number'}, got dtype {a.dtype} shape {a.shape}")
            attrs[k] = str(a.ravel()[0]) if k == "up" else float(a.ravel()[0])
    if "up" in attrs:
        attrs["up"] = known_up(attrs["up"])
    if attrs.get("up", "+Y") is None or not attrs.get("meters_per_unit", 1.0) > 0:
        raise FormatError(path, f"key 'up' / 'meters_per_unit': expected one of {' '.join(UP_AXES)} / a positive number")
    for k in ("uvs", "normals"):
        if k in arrays:
            attrs[k] = arrays[k]  # shapes checked with the sequence (validate_attributes)
    return finish(Vs3, F, path, fps=fps, file_fps=file_fps, name=name or path.stem, groups=groups or None, **attrs)


def _check_sizes(path: Path) -> None:
    """Refuse an array whose header promises more bytes than its archive member holds, before allocating it."""
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError):
        return  # np.load says what is wrong
    with zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            try:
                with zf.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    read = {(1, 0): np.lib.format.read_array_header_1_0,
                            (2, 0): np.lib.format.read_array_header_2_0}.get(version)
                    if read is None:
                        continue
                    shape, _, dtype = read(f)
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, SyntaxError, TypeError):
                continue  # an unreadable header: np.load reports it below
            need = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if need > info.file_size:
                raise FormatError(path, f"key {info.filename[:-4]!r}: header says shape {tuple(shape)} "
                                        f"({need} bytes) but the archive holds {info.file_size} (truncated or forged)")


def save_npz(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    compressed: bool = False,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as ``.npz`` (float64 vertices, int64 faces, fps, name, groups); ``compressed`` uses zip deflate."""
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    arrays = {"vertices": seq.vertices, "faces": seq.faces, "fps": np.float64(seq.fps)}
    if seq.name:
        arrays["name"] = np.str_(seq.name)
    for g, ids in seq.groups.items():
        arrays[_GROUP + g] = np.asarray(ids, np.int64)
    arrays.update(up=np.str_(seq.up), meters_per_unit=np.float64(seq.meters_per_unit),
                  start_frame=np.float64(seq.start_frame))
    for k in ("uvs", "normals"):
        if getattr(seq, k) is not None:
            arrays[k] = getattr(seq, k)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as f:
            (np.savez_compressed if compressed else np.savez)(f, **arrays)
    return [path]
