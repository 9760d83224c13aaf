"""zarr v3 stores: a sequence in chunks of frames, read on demand, written chunk by chunk.

Layout of ``x.zarr/`` (a zarr v3 group):

============================  ==============================================================
``vertices``                  ``(T, n, 3)`` float32 (or float64), chunks of ``(C, n, 3)`` frames
``faces``                     ``(m, 3)`` int64
``uvs``                       optional ``(m, 3, 2)`` float64 per face corner
``groups/<name>``             ``(k,)`` int64 vertex ids of each named group
group attribute ``meshseq``   ``format`` (1), ``frames`` (committed frames), ``fps``, ``name``,
                              ``up``, ``meters_per_unit``, ``start_frame``
============================  ==============================================================

The writer (:class:`ZarrWriter`) builds the store in a temporary folder beside the target and
renames it into place when every frame is written, so an output is complete or absent.  Inside,
each chunk is written whole (zarr's local store writes every file through a temporary and a
rename) before ``frames`` is raised past it, so a reader of a store under construction sees
whole chunks only: a chunk is complete or absent.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..core._fileutil import _umask, check_output
from ..core.errors import FormatError, UsageError
from ..core.axes import UP_AXES, known_up
from ..core.lazy import LazySequence, as_frames, chunk_frames_for
from ._common import OVERWRITE_HINT, AppendingWriter, require, write_chunks

__all__ = ["read_zarr", "save_zarr", "ZarrWriter", "ZarrFrames", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_ATTR = "meshseq"


def _zarr(verb: str = "reading"):
    zarr = require("zarr", ".zarr", "zarr", "zarr>=3", verb)
    if int(zarr.__version__.split(".")[0]) < 3:
        raise UsageError(f"{verb} .zarr needs zarr>=3 (found {zarr.__version__}): pip install 'meshseq[zarr]'")
    return zarr


class ZarrFrames:
    """Frame source over a store's ``vertices`` array (reads only the chunks a range touches)."""

    def __init__(self, array, n_frames: int):
        self.array = array
        self.n_frames = int(n_frames)
        self.n_vertices = int(array.shape[1])
        self.dtype = np.dtype(array.dtype)
        self.chunk_frames = int(array.chunks[0])

    def read(self, a: int, b: int) -> np.ndarray:
        return np.asarray(self.array[a:b])


def read_zarr(path, faces=None, fps=None):
    """Open a meshseq ``.zarr`` store; frames are read on demand (a :class:`~meshseq.streaming.LazySequence`).

    Raises
    ------
    FormatError
        Not a meshseq zarr store, a missing or malformed array or attribute, an incomplete store.
    """
    zarr = _zarr()
    s = os.fspath(path)
    if not Path(s).is_dir():
        raise FormatError(s, "no such zarr store (expected a folder)")
    try:
        root = zarr.open_group(s, mode="r")
    except Exception as e:  # zarr raises several kinds for a folder that is not a store
        raise FormatError(s, f"expected a zarr v3 group, could not open it ({type(e).__name__}: {str(e)[:80]})") from None
    meta = dict(root.attrs).get(_ATTR)
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION:
        raise FormatError(s, f"expected a meshseq store (group attribute {_ATTR!r} with format {FORMAT_VERSION})")
    names = set(root.array_keys())
    for key in ("vertices", "faces"):
        if key not in names:
            raise FormatError(s, f"missing array {key!r}")
    V = root["vertices"]
    if V.ndim != 3 or V.shape[2] != 3 or np.dtype(V.dtype).kind != "f":
        raise FormatError(s, f"array 'vertices': expected (T, n, 3) floats, got shape {V.shape} dtype {V.dtype}")
    try:
        frames = int(meta["frames"])
    except (KeyError, TypeError, ValueError):
        raise FormatError(s, f"attribute {_ATTR}.frames: expected the number of frames written") from None
    if frames != V.shape[0]:
        raise FormatError(s, f"incomplete store: {frames} of {V.shape[0]} frames written")
    if faces is None:
        F = np.asarray(root["faces"][...])
    else:
        F = faces.faces if hasattr(faces, "faces") else np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
        raise FormatError(s, f"array 'faces': expected (m, 3) ints, got shape {F.shape} dtype {F.dtype}")
    groups = {}
    if "groups" in set(root.group_keys()):
        g = root["groups"]
        for k in g.array_keys():
            groups[k] = np.asarray(g[k][...])
    uvs = np.asarray(root["uvs"][...]) if "uvs" in names else None
    up = known_up(meta.get("up", "+Y"))
    if up is None:
        raise FormatError(s, f"attribute {_ATTR}.up: expected one of {' '.join(UP_AXES)}, got {meta.get('up')!r}")
    try:
        file_fps = float(meta.get("fps", 30.0))
        mpu = float(meta.get("meters_per_unit", 1.0))
        start = float(meta.get("start_frame", 0.0))
    except (TypeError, ValueError):
        raise FormatError(s, f"attribute {_ATTR}: fps / meters_per_unit / start_frame must be numbers") from None
    name = meta.get("name") or Path(s.rstrip("/" + os.sep)).stem
    try:
        return LazySequence(ZarrFrames(V, frames), F, fps=fps or file_fps, name=name, groups=groups, up=up,
                            meters_per_unit=mpu, start_frame=start, uvs=uvs)
    except FormatError:
        raise
    except UsageError as e:
        raise FormatError(s, str(e)) from None


class ZarrWriter(AppendingWriter):
    """Append frames to a new ``.zarr`` store; the store appears at ``path`` on :meth:`close`.

    Parameters
    ----------
    path : str or Path
    like : MeshSequence or LazySequence
        Faces and attributes (its frames are not read).
    n_frames : int
        Frames that will be appended.
    chunk_frames : int, optional
        Frames per chunk (default: about 32 MB of float32 positions per chunk).
    float32 : bool
        Store float32 (default; what caches hold) or float64 (exact round trip of float64 frames).
    overwrite, inputs, overwrite_hint
        As for :func:`meshseq.save`.
    resume_key : str, optional
        Make the output resumable: the store is built in ``.<name>.partial`` beside the target (not a
        random temporary), tagged with this key (what made it: input, spec, options), and left there
        when the run is killed or interrupted.  :attr:`state` (a JSON dict) is saved with every
        chunk's commit.
    resume : bool
        With ``resume_key``: continue a partial store of the same key (:attr:`frames_committed` frames
        are there already; append from there); without one, start afresh.  A partial store of
        another key is refused (:class:`~meshseq.errors.UsageError`).
    """

    def __init__(self, path, like, n_frames: int, chunk_frames: int | None = None, float32: bool = True,
                 overwrite: bool = True, inputs=(), *, overwrite_hint: str = OVERWRITE_HINT,
                 resume_key: str | None = None, resume: bool = False):
        zarr = _zarr("writing")
        self.path = Path(os.fspath(path))
        check_output(self.path, overwrite, inputs, overwrite_hint)
        if self.path.exists() and not self.path.is_dir():
            raise UsageError(f"{self.path}: a .zarr output is a folder, but a file of that name exists")
        if self.path.is_dir() and any(self.path.iterdir()) and not (self.path / "zarr.json").is_file():
            raise UsageError(f"{self.path}: folder holds files that are not a zarr store; write to a new folder")
        n_frames = int(n_frames)
        if n_frames < 1:
            raise UsageError(f"{self.path}: expected at least one frame to write, got {n_frames}")
        self.n_frames, self.n_vertices = n_frames, int(like.n_vertices)
        self.dtype = np.dtype(np.float32 if float32 else np.float64)
        self.where, self.float32 = str(self.path), bool(float32)
        C = int(chunk_frames or chunk_frames_for(self.n_vertices, self.dtype.itemsize))
        if C < 1:
            raise UsageError(f"chunk_frames: expected a positive number, got {C}")
        self.chunk_frames = min(C, n_frames)
        parent = self.path.parent if str(self.path.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        self.resume_key = resume_key
        #: saved with every commit (resumable stores); what a resumed run reads back
        self.state: dict = {}
        #: frames found committed in a resumed partial store (0: a new store)
        self.resumed_from = 0
        self._done = 0
        self._buf: list[np.ndarray] = []
        self._buffered = 0
        self.files = [self.path]
        if resume_key is not None:
            self.tmp = parent / f".{self.path.name}.partial"
            if resume and self._reopen(zarr, n_frames):
                return
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp.mkdir()
        else:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=parent))
        os.chmod(self.tmp, 0o777 & ~_umask())
        try:
            self.root = zarr.open_group(str(self.tmp), mode="w", zarr_format=3)
            self.meta = {"format": FORMAT_VERSION, "frames": 0, "fps": float(like.fps), "name": like.name,
                         "up": like.up, "meters_per_unit": float(like.meters_per_unit),
                         "start_frame": float(like.start_frame), "chunk_frames": self.chunk_frames}
            if resume_key is not None:
                self.meta["resume"] = {"key": resume_key, "state": {}}
            self.root.attrs[_ATTR] = self.meta
            self.vertices = self.root.create_array(
                "vertices", shape=(n_frames, self.n_vertices, 3), chunks=(self.chunk_frames, self.n_vertices, 3),
                dtype=self.dtype, fill_value=np.nan)
            F = np.asarray(like.faces, np.int64)
            self.root.create_array("faces", shape=F.shape, chunks=F.shape, dtype=np.int64)[...] = F
            if like.uvs is not None:
                self.root.create_array("uvs", shape=like.uvs.shape, chunks=like.uvs.shape, dtype=np.float64)[...] = like.uvs
            if like.groups:
                g = self.root.create_group("groups")
                for k, ids in like.groups.items():
                    ids = np.asarray(ids, np.int64)
                    g.create_array(k, shape=ids.shape, chunks=ids.shape, dtype=np.int64)[...] = ids
        except BaseException:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise

    def _reopen(self, zarr, n_frames: int) -> bool:
        """Continue the partial store of this run (True), or False when there is none to continue."""
        if not (self.tmp / "zarr.json").is_file():
            return False
        try:
            root = zarr.open_group(str(self.tmp), mode="r+")
            meta = dict(root.attrs)[_ATTR]
            V = root["vertices"]
            key = meta["resume"]["key"]
        except Exception:  # a partial store too broken to continue: start afresh
            return False
        if key != self.resume_key or V.shape != (n_frames, self.n_vertices, 3) or np.dtype(V.dtype) != self.dtype \
                or int(V.chunks[0]) != self.chunk_frames:
            raise UsageError(f"{self.tmp}: a partial output of another run (input, spec, options or chunk size differ); "
                             "run without --resume to start over")
        self.root, self.meta, self.vertices = root, meta, V
        self._done = self.resumed_from = int(meta["frames"])
        self._given = self._done
        self.state = dict(meta["resume"].get("state") or {})
        return True

    @property
    def store_path(self) -> Path:
        """Where the store is built until :meth:`close` (workers write their chunks there)."""
        return self.tmp

    def commit_written(self, a: int, e: int) -> None:
        """Commit frames ``a:e`` that someone else (a worker) wrote into :attr:`store_path` whole chunks of,
        in order: ``a`` must be :attr:`frames_committed`."""
        if a != self._done or self._buffered or not (e - a == self.chunk_frames or e == self.n_frames):
            raise UsageError(f"{self.where}: expected whole chunks committed in order from frame {self._done}, got {a}:{e}")
        self._given += e - a
        self._commit(e)

    @property
    def frames_committed(self) -> int:
        """Frames in whole chunks written (``frames`` in the store)."""
        return self._done

    def append(self, V) -> None:
        """Append frames ``V`` ((k, n, 3) or (n, 3)); whole chunks are written as soon as they fill."""
        V = self._frames(V)
        self._buf.append(V.astype(self.dtype, copy=False))
        self._buffered += V.shape[0]
        C = self.chunk_frames
        while self._buffered >= C or (self._buffered and self._done + self._buffered == self.n_frames):
            block = np.concatenate(self._buf) if len(self._buf) > 1 else self._buf[0]
            k = min(C, block.shape[0])
            self._write_chunk(block[:k])
            rest = block[k:]
            self._buf = [rest] if rest.shape[0] else []
            self._buffered = rest.shape[0]

    def _write_chunk(self, block: np.ndarray) -> None:
        a = self._done
        self.vertices[a : a + block.shape[0]] = block
        self._commit(a + block.shape[0])

    def _commit(self, e: int) -> None:
        self._done = e
        self.meta["frames"] = self._done  # the commit: readers trust frames, not the array's shape
        if self.resume_key is not None:
            self.meta["resume"]["state"] = self.state
        self.root.attrs[_ATTR] = self.meta

    def close(self) -> list[Path]:
        """Check every frame came and move the store into place (replacing an earlier one)."""
        self._check_count()
        if self.resume_key is not None:  # a finished store is a plain one
            self.meta.pop("resume", None)
            self.root.attrs[_ATTR] = self.meta
        if self.path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".old", dir=self.tmp.parent))
            os.replace(self.path, old / self.path.name)
            os.replace(self.tmp, self.path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.tmp, self.path)
        return self.files

    def abort(self) -> None:
        """Drop what was written (no output appears)."""
        with contextlib.suppress(OSError):
            shutil.rmtree(self.tmp, ignore_errors=True)

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and self.resume_key is not None and issubclass(exc_type, KeyboardInterrupt):
            return False  # interrupted (Ctrl-C, SIGTERM): the partial store stays for --resume
        return super().__exit__(exc_type, exc, tb)


def save_zarr(seq, path, overwrite: bool = True, inputs=(), chunk_frames: int | None = None, float32: bool = True,
              *, overwrite_hint: str = OVERWRITE_HINT):
    """Save a sequence (eager or lazy) as a ``.zarr`` store, chunk by chunk (never all frames at once
    beyond what ``seq`` holds itself).  ``float32=False`` keeps float64 (an exact round trip)."""
    lazy = as_frames(seq)
    w = ZarrWriter(path, lazy, lazy.n_frames, chunk_frames=chunk_frames, overwrite=overwrite, inputs=inputs,
                   float32=float32, overwrite_hint=overwrite_hint)
    return write_chunks(w, lazy, chunk_frames)
