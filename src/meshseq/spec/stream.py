"""A streamed edit: read, solve and write chunk by chunk, for sequences bigger than memory (issue 13).

:func:`stream_edit` does what :meth:`Editor.propagate <meshseq.spacetime.editor.Editor.propagate>`
does for a spec with handles and keyframes, with the same solver defaults, with memory bounded by a
few chunks of frames, the factorization and a few ``(T, k, 3)`` arrays of the moved handles'
vertices (``k`` of them), not by the number of frames:

1. the keyframes are solved by an :class:`Editor` built on the keyframe frames (and frame 0) only,
   so their solutions are the Editor's own;
2. one pass over the input gathers what the per-frame stage needs from the whole sequence and is
   small: the root frames (a rigid fit of a vertex sample), per moved handle its centroid and rigid
   motion, its vertices' input positions and, for the default ``handle_paths = "rotations"``, where the
   propagated rotations carry them (:class:`.paths.RotationPaths`, one right-hand side and one solve
   per frame);
3. the moved handles' positions in every frame follow (eq. 5 trajectories, smoothed rotation paths:
   :meth:`.paths.RotationPaths.settle`), and the keyframe rotation logs and weights as ``propagate``
   computes them;
4. a second pass reads each chunk, reconstructs its frames with the one factorization
   (:class:`ChunkSolver`, the same code in-process and on Dask workers; in-process with the right-hand
   sides pass 1 computed for the rotation paths, kept in a temporary file up to :data:`RHS_KEEP_BYTES`),
   refines the frames whose
   sampled distortion exceeds ``refine_target`` times the keyframes' (:mod:`.refine`; a frame's ALS
   count depends on its neighbours' distortion within :data:`LOOKAHEAD` frames, so a chunk is
   written once the next one is reconstructed) and appends it to an appending writer
   (:func:`meshseq.streaming.open_writer`): zarr, PC2, MDD, OBJ sequence.

The result equals ``propagate`` to round-off (tested).  ``resume=True`` (``meshseq edit --stream
--resume``) continues a killed or interrupted run to a zarr store from its last committed chunk: the
store is built in ``.<name>.partial`` tagged with a key of the input, spec and options, and passes
1-3 (deterministic) are redone, pass 4 starts at the first missing chunk.  ``workers=N`` /
``scheduler=`` run pass 4 on Dask (:mod:`.distributed`).  Not streamed: the report's quality and
distortion series (the streamed report has counts, constraint errors at keyframes, refinement counts
and timings), ``volume = "offset"``, ``solver.control_mesh``, the ``§4`` modes.  ``docs/scale.md``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import warnings
from collections import deque
from typing import Callable

import numpy as np

from ..core.errors import SpecError, UsageError
from .. import __version__
from ..core.sequence import MeshSequence, MeshWarning
from ..io import format_for
from ..streaming import LazySequence, as_frames, open_sequence, open_writer
from ..spacetime.distributed import run_chunks
from ..spacetime.editor import Editor
from ..spacetime.handles import HandleTarget, select_handles
from ..spacetime.interpolation import key_weights
from ..spacetime.paths import PATH_SMOOTHING, RotationPaths, smooth_deviation
from ..spacetime.propagation import key_values
from ..spacetime.quality import sample_ids, sampled_distortion
from ..spacetime.reconstruct import FrameSystem, batched_local_frames
from ..spacetime.refine import RAMP, REFINE_MAX, iteration_counts
from ..spacetime.roots import root_stride
from ..spacetime.rigid import from_root, rigid_fit, root_frames, to_root
from .models import load_spec
from ..core.allocator import MALLOC_ARENAS, limit_malloc_arenas

log = logging.getLogger(__name__)  # stage and pass-1 chunk lines (INFO) for long runs
from ..spacetime.trajectory import apply_trajectories, handle_motion, handle_trajectories
from ..spacetime._kernels import propagated_rhs

__all__ = ["stream_edit", "eta_line", "ChunkSolver", "LOOKAHEAD", "limit_malloc_arenas"]

#: a frame's refinement count depends on the sampled distortion of the frames this close (refine.RAMP)
LOOKAHEAD = -(-REFINE_MAX // RAMP)

#: a per-frame array of the moved handles' vertices (``(T, k, 3)`` float64) bigger than this many bytes
#: lives in a temporary file, read and written by frame ranges, so that memory stays flat in T
SPILL_BYTES = 32 * 2**20
#: frames of the moved handles' vertices worked on at once between the passes: this many numbers (32 MB)
WINDOW_ELEMENTS = 2**22
#: pass 1's right-hand sides (the free rows, ``T x n_free x 3`` float64: the size of the float64 output) are
#: kept for pass 2 -- in a temporary file past ``spill_bytes`` -- when they take at most this many bytes and at
#: most :data:`RHS_DISK_FRACTION` of the free space of the temporary directory; else pass 2 computes them again.
#: 27k x 250: 160 MB, kept; 1M x 1,000 would be 21.5 GB of writes through the page cache, which a 4 GiB
#: memory group (the issue's bar) would have to reclaim while writing back: not kept (as measured for that bar)
RHS_KEEP_BYTES = 8 * 2**30
RHS_DISK_FRACTION = 0.5


def _pread_exact(fd: int, out: np.ndarray, off: int) -> None:
    """Fill the contiguous array ``out`` with the bytes of file ``fd`` from byte ``off`` on (short reads
    retried; end of file before ``out`` is full is an error)."""
    buf = memoryview(out.view(np.uint8))
    while buf.nbytes:
        got = os.preadv(fd, [buf], off)
        if got <= 0:
            raise OSError(f"short read of a temporary file of the streamed edit at byte {off}")
        buf, off = buf[got:], off + got


class _Rows:
    """A ``(T,) + shape`` float64 array read and written by frame ranges: in memory up to ``limit`` bytes,
    else in an unnamed temporary file (``dir``; the system's temporary directory by default), so that a
    long sequence's per-frame arrays do not grow the process.  Unwritten rows are zero."""

    def __init__(self, T: int, shape: tuple, limit: int = SPILL_BYTES, dir=None):
        self.T, self.shape = int(T), tuple(int(x) for x in shape)
        self.row = int(np.prod(self.shape, dtype=np.int64)) * 8
        self.spilled = self.T * self.row > limit
        if self.spilled:
            import tempfile

            self._f = tempfile.TemporaryFile(dir=dir, prefix="meshseq-stream-")
            self._f.truncate(self.T * self.row)
            self._a = None
        else:
            self._a = np.zeros((self.T,) + self.shape)

    def read(self, a: int, e: int) -> np.ndarray:
        """Rows ``a:e`` (a new array)."""
        if not self.spilled:
            return self._a[a:e].copy()
        out = np.empty((max(0, e - a),) + self.shape)
        _pread_exact(self._f.fileno(), out.reshape(-1), a * self.row)
        return out

    def read_columns(self, a: int, e: int, c0: int, c1: int) -> np.ndarray:
        """Numbers ``c0:c1`` of each flattened row ``a:e``, ``(e - a, c1 - c0)`` (a new array): one read per
        row, so a window of many frames can be worked on a band of columns at a time."""
        if not self.spilled:
            return self._a.reshape(self.T, -1)[a:e, c0:c1].copy()
        out = np.empty((max(0, e - a), c1 - c0))
        for r in range(out.shape[0]):
            _pread_exact(self._f.fileno(), out[r], (a + r) * self.row + c0 * 8)
        return out

    def write(self, a: int, X: np.ndarray) -> None:
        """Rows ``a : a + len(X)`` set to ``X``."""
        if not self.spilled:
            self._a[a : a + X.shape[0]] = X
            return
        buf = memoryview(np.ascontiguousarray(X, np.float64).reshape(-1).view(np.uint8))
        off = a * self.row
        while buf.nbytes:
            got = os.pwrite(self._f.fileno(), buf, off)
            buf, off = buf[got:], off + got

    def __getitem__(self, k):
        if isinstance(k, slice):
            a, e, step = k.indices(self.T)
            assert step == 1
            return self.read(a, e)
        k = int(k)
        return self.read(k, k + 1)[0]

    def close(self) -> None:
        if self.spilled:
            self._f.close()
        self._a = None


def _smoothing_margin(weight: float, eps: float = 1e-18) -> int:
    """Frames past which a deviation's influence on :func:`.paths.smooth_deviation` is below ``eps`` (relative):
    its system ``I + w D2^T D2`` is banded and its inverse decays by ``|z|`` per frame, ``z`` the root inside
    the unit circle of ``1 + w (z - 2 + 1/z)^2 = 0`` (0.41 for the default weight 0.5)."""
    if weight <= 0:
        return 0
    rate = min(abs(z) for z in np.roots([weight, -4 * weight, 6 * weight + 1, -4 * weight, weight]) if abs(z) < 1)
    return int(np.ceil(np.log(eps) / np.log(rate)))


class _Frames:
    """``seq.vertices[k]`` for a lazy sequence, one frame at a time (what handle selectors read)."""

    def __init__(self, lazy):
        self.lazy = lazy

    def __getitem__(self, k):
        return np.asarray(self.lazy.frame(int(k)), np.float64)


class _SelectView:
    def __init__(self, lazy):
        self.n_vertices, self.n_frames, self.groups = lazy.n_vertices, lazy.n_frames, lazy.groups
        self.vertices = _Frames(lazy)


def _editor_on_keyframes(lazy, spec, options):
    """An Editor on frame 0 and the keyframes only; returns ``(editor, frames kept, positions, influences)``."""
    T = lazy.n_frames
    handles = select_handles(spec.handles, _SelectView(lazy))
    for i, kf in enumerate(spec.keyframes):
        if kf.frame >= T:
            raise SpecError(f"expected a frame in 0..{T - 1}, got {kf.frame}", key=f"keyframes[{i}].frame")
    keep = sorted({0} | {int(kf.frame) for kf in spec.keyframes})
    small = MeshSequence(np.stack([np.asarray(lazy.frame(f), np.float64) for f in keep]), lazy.faces,
                         fps=lazy.fps, name=lazy.name, groups=lazy.groups, _validated=True)
    kw = spec.solver.model_dump()
    if kw.get("control_mesh") is not None:
        raise UsageError("a streamed edit does not take solver.control_mesh yet (docs/scale.md)")
    kw.update({k: v for k, v in options.items() if not (k == "control_mesh" and v is None)})
    kw.pop("control_mesh", None)
    unstreamed = {"volume": "none"} if kw.get("volume", "none") != "none" else {}
    if unstreamed:
        warnings.warn(MeshWarning(f"the streamed edit runs volume = 'none' (volume = {kw['volume']!r} is not streamed; "
                                  "see docs/scale.md)"))
        kw.update(unstreamed)
    ed = Editor(small, handles, **kw)
    ed.stream_overrides = unstreamed
    pos = {f: i for i, f in enumerate(keep)}
    influences = {}
    for kf in spec.keyframes:
        targets = {name: HandleTarget.from_spec(t) for name, t in kf.handles.items()}
        ed.set_keyframe(pos[int(kf.frame)], targets)  # influence is used by the weights below, in real frames
        influences[int(kf.frame)] = None if kf.influence is None else tuple(kf.influence)
    return ed, keep, pos, influences


class ChunkSolver:
    """The per-frame stage of a streamed edit: everything a chunk's reconstruction needs besides its input
    frames, small enough to ship once to every Dask worker (the factorization is made where it is used,
    once per process, and not pickled).

    ``solve(a, Vs, W, keys)`` -> ``(out, d)``: frames ``a .. a + len(Vs)`` reconstructed (keyframes copied
    from ``keys {frame: (n, 3)}``, unreached frames returned as read) with the moved handles' vertices at
    ``W (len(Vs), k, 3)``, and the sampled distortion ``d`` of each (NaN where not reconstructed; all NaN
    when no refinement is asked for).  ``refine(Vs, out, its)``: ``its[i]`` ALS iterations on frame ``i``.
    """

    def __init__(self, ed: Editor, C, keyvals, reached, is_key, cat, refine_limit: float):
        sys_ = ed.system
        self.F, self.n, self.con, self.weights, self.backend = sys_.F, sys_.n, sys_.constrained, sys_.weights, sys_.backend
        self.C, self.keyvals, self.reached, self.is_key, self.cat = C, keyvals, reached, is_key, cat
        self.propagation, self.refine_iterations, self.step = ed.propagation, ed.refine_iterations, ed.chunk_size
        self.refine_limit = float(refine_limit)
        self.sample = sample_ids(self.n) if self.refine_limit > 0 else None
        self._system = sys_

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_system"] = None  # rebuilt (factored) by the process that uses it
        d.pop("_io", None)  # a worker's open input and output (spacetime.distributed)
        return d

    @property
    def system(self) -> FrameSystem:
        if self._system is None:
            self._system = FrameSystem(self.F, self.n, self.con, self.weights, backend=self.backend)
        return self._system

    def solve(self, a: int, Vs: np.ndarray, W: np.ndarray, keys: dict, rhs: "_Rows | None" = None):
        sys_ = self.system
        B = Vs.shape[0]
        e = a + B
        out = Vs.copy()
        for t, U in keys.items():
            out[int(t) - a] = U
        Uc = Vs[:, self.con].copy()
        Uc[:, self.cat] = W
        todo = np.flatnonzero(self.reached[a:e] & ~self.is_key[a:e])
        todo = sys_.order_frames(Vs, todo)  # cotan: repeated shapes of the chunk together (as propagate does)
        for s in range(0, todo.size, self.step):
            loc = todo[s : s + self.step]
            if loc[-1] - loc[0] + 1 == loc.size:
                loc = slice(int(loc[0]), int(loc[-1]) + 1)
            glob = loc + a if not isinstance(loc, slice) else slice(loc.start + a, loc.stop + a)
            if self.propagation == "displacement":
                vals = (self.C[glob] @ self.keyvals).reshape(-1, self.n, 3)
                Fr = batched_local_frames(Vs[loc], self.F, sys_.rings)
                out[loc] = Vs[loc] + np.einsum("bnac,bnc->bna", Fr, vals)
            else:
                if rhs is not None:  # the free rows pass 1 computed for the rotation paths (the same numbers)
                    U = sys_.solve_rhs(sys_.matrices(None), _kept_rhs(rhs, glob, self.n, sys_.free), Uc[loc])
                else:
                    U = sys_.solve_propagated(Vs[loc], self.C[glob], self.keyvals, Uc[loc])
                if self.refine_iterations:
                    U = sys_.refine(Vs[loc], U, self.refine_iterations)
                out[loc] = U
        d = np.full(B, np.nan)
        if self.sample is not None and todo.size:
            fr = np.sort(todo)
            for s in range(0, fr.size, self.step):
                ts = fr[s : s + self.step]
                d[ts] = sampled_distortion(Vs[ts], out[ts], sys_.rings, self.sample)
        return out, d

    def refine(self, Vs: np.ndarray, out: np.ndarray, its: np.ndarray) -> np.ndarray:
        """Frames of ``out`` refined in place by their counts ``its`` (grouped by count, as refine_where_needed)."""
        for k in np.unique(its[its > 0]):
            fr = np.flatnonzero(its == k)
            for s in range(0, fr.size, self.step):
                ts = fr[s : s + self.step]
                out[ts] = self.system.refine(Vs[ts], out[ts], int(k))
        return out

    def counts(self, d: np.ndarray, a: int, e: int) -> np.ndarray:
        """ALS counts of frames ``a:e`` from the sampled distortions ``d (T,)`` (NaN: not reconstructed),
        known on ``a - LOOKAHEAD .. e + LOOKAHEAD``."""
        T = d.shape[0]
        lo, hi = max(0, a - LOOKAHEAD), min(T, e + LOOKAHEAD)
        fr = np.flatnonzero(~np.isnan(d[lo:hi]))
        its = iteration_counts(d[lo:hi][fr], fr, self.refine_limit, hi - lo)
        return its[a - lo : e - lo]


def _kept_rhs(rhs: "_Rows", glob, n: int, free: np.ndarray) -> np.ndarray:
    """The right-hand side ``(n, B, 3)`` of the frames ``glob`` (a slice or indices) from their kept free rows
    (the constrained rows are not read by :meth:`FrameSystem.solve_rhs`: left unset)."""
    if isinstance(glob, slice):
        R = rhs.read(glob.start, glob.stop)
    else:
        lo = int(glob.min())
        R = rhs.read(lo, int(glob.max()) + 1)[glob - lo]
    b = np.empty((n, R.shape[0], 3))
    b[free] = np.moveaxis(R, 0, 1)
    return b


def _keep_rhs(T: int, n_free: int, spill_bytes: int) -> bool:
    """Whether pass 1's right-hand sides (``T x n_free x 3`` float64) are kept for pass 2: in memory up to
    ``spill_bytes``, else on disk up to :data:`RHS_KEEP_BYTES` when they fit :data:`RHS_DISK_FRACTION` of the
    temporary directory's free space."""
    import shutil
    import tempfile

    need = T * n_free * 3 * 8
    if need <= spill_bytes:
        return True
    if need > RHS_KEEP_BYTES:
        return False
    try:
        return need <= RHS_DISK_FRACTION * shutil.disk_usage(tempfile.gettempdir()).free
    except OSError:
        return False


def _settle(paths: RotationPaths, P_ids: _Rows, W: _Rows, dev: _Rows, todo_all: np.ndarray, blk: int,
            smooth: float = PATH_SMOOTHING) -> None:
    """:meth:`RotationPaths.settle` window by window: ``dev`` (the paths' deviations from the eq. (5)
    positions ``W``) smoothed in time on windows of ``core = max(blk, margin)`` frames with
    :func:`_smoothing_margin` frames either side, then each handle placed rigidly on ``W + dev``, ``blk``
    frames at a time; ``W`` is updated in place.

    Memory: the smoothed core (``core`` frames) and ``blk``-frame temporaries, not ``T``'s and not the
    window's: the smoothing is independent per coordinate, so a window is read and solved a band of
    columns at a time (:data:`WINDOW_ELEMENTS` numbers).  A whole window of every coordinate, as the
    first version read, was ``core + 2 margin = 141`` frames: at a million vertices (81,593 moved) 276 MB
    a copy, and the banded solve's copies of it made the ~1.1 GB transient between the passes."""
    T = W.T
    margin = _smoothing_margin(smooth)
    core = max(blk, margin)
    width = int(np.prod(dev.shape, dtype=np.int64))
    for a in range(0, T, core):
        e = min(a + core, T)
        if not todo_all[a:e].any():
            continue
        lo, hi = max(0, a - margin), min(T, e + margin)
        band = max(1, WINDOW_ELEMENTS // max(1, hi - lo))
        x = np.empty((e - a, width))
        for c in range(0, width, band):
            ce = min(c + band, width)
            x[:, c:ce] = smooth_deviation(dev.read_columns(lo, hi, c, ce), todo_all[lo:hi], smooth, lo, T)[a - lo : e - lo]
        x = x.reshape((e - a,) + dev.shape)
        for s in range(a, e, blk):  # the rigid placement is per frame: blk frames at a time
            se = min(s + blk, e)
            loc = np.flatnonzero(todo_all[s:se])
            if loc.size:
                W.write(s, paths.settle(P_ids.read(s, se)[loc], W.read(s, se), x[s - a : se - a], loc, smooth=0.0))
        del x


def _resume_key(lazy, spec, options, size, writer_options) -> str:
    """What a partial output must have been made by to be continued: input (sizes, first and last frame,
    name), spec, options, chunk size, output dtype and the meshseq version."""
    T = lazy.n_frames
    h = hashlib.sha256()
    h.update(json.dumps({"spec": spec.to_dict(), "options": {k: repr(v) for k, v in sorted(options.items())},
                         "frames": T, "vertices": lazy.n_vertices, "dtype": str(lazy.dtype), "chunk": size,
                         "writer": {k: repr(v) for k, v in sorted((writer_options or {}).items())},
                         "name": lazy.name, "version": __version__}, sort_keys=True, default=str).encode())
    for f in sorted({0, T - 1}):
        h.update(np.ascontiguousarray(lazy.frame(f)).tobytes())
    h.update(np.ascontiguousarray(lazy.faces).tobytes())
    return h.hexdigest()[:32]


def _cap_arenas() -> None:
    """:func:`meshseq.core.allocator.limit_malloc_arenas` with ``MESHSEQ_MALLOC_ARENAS`` (default
    :data:`MALLOC_ARENAS`; ``0``: leave glibc's default).  Measured (docs/scale.md, "the allocator"): the
    CLI's streamed edit of 27k x 250 peaks at 835-842 MB with the cap against 937-992 MB without, at the
    same CPU.  It only stops *new* arenas: a caller that opened a zarr store before (its threads have
    theirs) gets less from it."""
    raw = os.environ.get("MESHSEQ_MALLOC_ARENAS", "").strip()
    try:
        n = int(raw) if raw else MALLOC_ARENAS
    except ValueError:
        raise UsageError(f"MESHSEQ_MALLOC_ARENAS: expected a whole number of arenas (0: glibc's default), got {raw!r}") from None
    if n > 0:
        limit_malloc_arenas(n)


def stream_edit(inp, spec, out, chunk_frames: int | None = None, progress: Callable | None = None,
                overwrite: bool = True, inputs=(), overwrite_hint: str = "pass overwrite=True",
                writer_options: dict | None = None, resume: bool = False, workers: int | None = None,
                scheduler: str | None = None, faces=None, spill_bytes: int = SPILL_BYTES, **options) -> dict:
    """Edit a sequence from a spec, reading and writing chunk by chunk.

    Parameters
    ----------
    inp : str, Path, LazySequence or MeshSequence
        The input (a path is opened with :func:`meshseq.streaming.open_sequence`: zarr, PC2, MDD and OBJ
        sequences are read on demand).  Dask workers open it themselves: give a path then.
    spec : path, dict, str or EditSpec
        Handles and keyframes (no advanced sections).
    out : str or Path
        ``.zarr``, ``.pc2``, ``.mdd`` or an OBJ sequence (folder / pattern).
    chunk_frames : int, optional
        Frames read, solved and written together (default: the writer's chunk, about 32 MB).
    progress : callable, optional
        ``progress(frames_done, total, seconds_elapsed)`` after each chunk.
    overwrite, inputs, overwrite_hint
        As for :func:`meshseq.save`.
    writer_options : dict, optional
        Passed to the writer (``float32=False`` for a float64 zarr store ...).
    resume : bool
        Continue the partial ``.zarr`` output a killed run left (from its last committed chunk).
    workers, scheduler
        Run the per-frame stage on Dask: a ``LocalCluster`` of ``workers`` processes, or the cluster at
        ``scheduler`` (``tcp://host:8786``).  Default: in-process, Dask not imported.
    faces : path or array, optional
        Faces for a point-cache input path (and for the workers that open it).
    spill_bytes : int
        The moved handles' per-frame arrays (``T x k x 3`` float64, a few of them) bigger than this go to
        temporary files read by frame ranges (memory flat in T; default :data:`SPILL_BYTES`, 32 MB).
    **options
        Solver overrides as for :func:`meshseq.edit` (``weights``, ``iterations`` ...).

    Returns
    -------
    dict
        A report: ``frames``, ``vertices``, ``keyframes``, ``frames_reconstructed``, ``chunk_frames``,
        ``max_constraint_error`` (handles at keyframes, absolute), ``refined`` (frames, iterations),
        ``handle_paths`` (what ran, and why eq. (5) paths when so), ``resumed_from``, ``kept_rhs_bytes`` /
        ``kept_rhs_spilled`` (pass 1's right-hand sides kept for pass 2, and whether in a file), ``timings``.
    """
    t_all = time.perf_counter()
    _cap_arenas()  # before the input is opened: zarr's threads, numba's, start from here on
    path = None
    if isinstance(inp, LazySequence):
        lazy = inp
    elif isinstance(inp, MeshSequence):
        lazy = as_frames(inp)
    else:
        path = os.fspath(inp)
        lazy = open_sequence(path, faces=faces)
    spec = load_spec(spec)
    if spec.has_advanced():
        raise UsageError("a streamed edit takes handles and keyframes only; the advanced sections are not streamed yet")
    T, n = lazy.n_frames, lazy.n_vertices
    timings = {}
    zarr_out = format_for(out, writing=True).name == "zarr"
    if resume and not zarr_out:
        raise UsageError(f"--resume: expected a .zarr output (chunks committed whole), got {out}")
    distributed = workers is not None or scheduler is not None
    if distributed and path is None:
        raise UsageError("--workers / --scheduler: the input must be a file or store the workers can open, not an array")

    t0 = time.perf_counter()
    ed, keep, pos, influences = _editor_on_keyframes(lazy, spec, options)
    if not ed.keyframes:
        raise UsageError("a streamed edit needs at least one keyframe")
    sys_ = ed.system
    con = sys_.constrained
    timings["factor"] = time.perf_counter() - t0
    log.info("keyframe editor built and solved: %.1f s", timings["factor"])

    t0 = time.perf_counter()
    small_kf = ed.keyframes
    Uk, Rk = ed.keyframe_solutions(small_kf)
    frames = [keep[i] for i in small_kf]  # real frame numbers, ascending
    Vk = ed.seq.vertices[small_kf]
    timings["keyframes"] = time.perf_counter() - t0
    C, reached = key_weights(T, [(f, influences[f]) for f in frames], ed.outside)
    kf_idx = np.asarray(frames, dtype=np.int64)
    moving = np.any(Uk != Vk, axis=(1, 2))
    reached = reached & np.any(C[:, moving] != 0.0, axis=1)
    is_key = np.zeros(T, bool)
    is_key[kf_idx] = True
    todo_all = reached & ~is_key
    moved, cat, ids, sl = ed.moved_handles(Uk, Vk)
    h = len(sl)
    local_translation = ed.propagation == "local_translation"
    keyvals = key_values(Vk, Uk, Rk, ed.seq.faces, sys_.rings, ed.propagation)
    stride = root_stride(ed.seq.n_vertices)  # the sample the Editor's root frames fit (ed.seq has the input's vertices)

    # the default handle paths: where the rotations carry the moved handles (built on the keyframe frames)
    paths = reason = None
    if h and todo_all.any() and ed.propagation == "rotations" and ed.handle_paths == "rotations":
        Ak, bk = root_frames(ed.seq.vertices, stride=stride)
        paths, reason = RotationPaths.build(ed, sys_, ids, sl, moved, np.asarray(small_kf), Uk, Rk, Ak, bk)

    # pass 1: per frame, what the trajectories need from the whole sequence -- root frames, per moved
    # handle its centroid and rigid motion, its vertices, and where the rotations carry them (paths)
    t0 = time.perf_counter()
    V0 = ed.seq.vertices[0]
    sub0 = V0[::stride]
    A, b = np.empty((T, 3, 3)), np.empty((T, 3))
    c_hat, H = np.empty((T, h, 3)), np.empty((T, h, 3, 3))
    # the (T, k, 3) arrays of the moved handles' vertices: in temporary files past spill_bytes (flat in T)
    P_ids = _Rows(T, (ids.size, 3), spill_bytes)
    targets = _Rows(T, (ids.size, 3), spill_bytes) if paths is not None else None
    # pass 1's right-hand sides, reused by pass 2 in this process (Dask workers read no client file)
    free = sys_.free
    kept = _Rows(T, (free.size, 3), spill_bytes) if (
        paths is not None and not distributed and _keep_rhs(T, free.size, spill_bytes)) else None
    if paths is not None:
        paths.A, paths.b = A, b  # RotationPaths.targets reads the root frames of the frames asked for
    step = ed.chunk_size
    size = int(chunk_frames or (writer_options or {}).get("chunk_frames") or 0) or None
    for a in range(0, T, size or lazy.chunk_frames):
        V = np.asarray(lazy.read(a, min(a + (size or lazy.chunk_frames), T)), np.float64)
        e = a + V.shape[0]
        subc = V[:, ::stride]
        A[a:e], b[a:e] = rigid_fit(np.broadcast_to(sub0, subc.shape), subc)
        if a == 0:
            A[0], b[0] = np.eye(3), 0.0  # as root_frames
        P_ids.write(a, V[:, ids])
        if h and not local_translation:
            c_hat[a:e], H[a:e] = handle_motion(to_root(V[:, ids], A[a:e], b[a:e]), sl, P0=V0[ids])
        if paths is not None:
            loc = np.flatnonzero(todo_all[a:e])
            tg = np.zeros((e - a, ids.size, 3))
            for s in range(0, loc.size, step):
                ls = loc[s : s + step]
                ts = ls + a
                rhs = propagated_rhs(paths.held.W, V[ls], paths.held.F, paths.held.rings, C[ts], keyvals)
                tg[ls] = paths.targets(ts, V[ls], rhs, C[ts])
                if kept is not None:
                    for j, t in enumerate(ts):
                        kept.write(int(t), rhs[free, j][None])
                del rhs
            targets.write(a, tg)
            del tg
        del V, subc
        log.info("pass 1: frames %d-%d of %d, %.1f s", a, e, T, time.perf_counter() - t0)
    timings["gather"] = time.perf_counter() - t0

    # the moved handles' vertices in every frame: eq. (5) trajectories, or the rotation paths
    t0 = time.perf_counter()
    W = P_ids
    if h:  # in blocks of frames, so that the temporaries are a block's, not (T, k, 3)
        W = _Rows(T, (ids.size, 3), spill_bytes)
        Pk = to_root(Uk[:, ids], A[kf_idx], b[kf_idx])
        P_at_keys = to_root(np.stack([P_ids[f] for f in kf_idx]), A[kf_idx], b[kf_idx])
        if local_translation:
            D = (Pk - P_at_keys).reshape(len(frames), -1)
        else:
            G, cc = handle_trajectories(c_hat, H, kf_idx, P_at_keys, Pk, C, reached, sl)
        blk = max(1, WINDOW_ELEMENTS // max(1, 3 * ids.size))
        for a in range(0, T, blk):
            e = min(a + blk, T)
            Pa = P_ids.read(a, e)
            P = to_root(Pa, A[a:e], b[a:e])
            Pn = P + (C[a:e] @ D).reshape(P.shape) if local_translation else apply_trajectories(
                P, G[a:e], cc[a:e], c_hat[a:e], sl)
            Wa = from_root(Pn, A[a:e], b[a:e])
            r = ~reached[a:e]
            Wa[r] = Pa[r]
            for k, f in enumerate(frames):
                if a <= f < e:
                    Wa[f - a] = Uk[k][ids]
            W.write(a, Wa)
            if paths is not None:  # targets become the deviations from eq. (5), on the frames reconstructed
                m = todo_all[a:e]
                tg = targets.read(a, e)
                tg[~m] = 0.0  # keyframes and unreached frames
                tg[m] -= Wa[m]
                targets.write(a, tg)
        if paths is not None:
            _settle(paths, P_ids, W, targets, todo_all, blk)
        P_ids.close()
    del H
    if targets is not None:
        targets.close()
    err = 0.0
    for k, f in enumerate(frames):  # the constraint error at the keyframes (handles where the spec puts them)
        Uc = Vk[k][con].copy()
        Uc[cat] = W[f]
        err = max(err, float(np.abs(Uk[k][con] - Uc).max()) if con.size else 0.0)
    timings["trajectories_rotations"] = time.perf_counter() - t0
    log.info("handle trajectories and paths: %.1f s", timings["trajectories_rotations"])

    refine_on = ed.refine_target > 0 and ed.propagation != "displacement" and bool(todo_all.any())
    limit = 0.0
    if refine_on:
        Uk_out = Uk
        limit = ed.refine_target * float(sampled_distortion(Vk, Uk_out, sys_.rings, sample_ids(n)).max())
    solver = ChunkSolver(ed, C, keyvals, reached, is_key, cat, limit if refine_on else 0.0)
    key_row = {int(f): k for k, f in enumerate(frames)}

    # pass 2: read, reconstruct, refine, write
    t0, c0 = time.perf_counter(), time.process_time()
    wopts = dict(writer_options or {})
    if zarr_out:
        if size:
            wopts["chunk_frames"] = size
        wopts["resume_key"] = _resume_key(lazy, spec, options, size, writer_options)
        wopts["resume"] = resume
    d = np.full(T, np.nan)
    refined = {"frames": 0, "iterations": 0}
    with open_writer(out, lazy, T, overwrite=overwrite, inputs=inputs, overwrite_hint=overwrite_hint, **wopts) as w:
        size = int(size or getattr(w, "chunk_frames", None) or lazy.chunk_frames)
        start = int(getattr(w, "resumed_from", 0))
        if start:
            st = w.state
            tail = st.get("d_tail") or []
            d[start - len(tail) : start] = [np.nan if x is None else x for x in tail]
            refined = dict(st.get("refined") or refined)

        def keys_of(a, e):
            return {t: Uk[key_row[t]] for t in range(a, e) if t in key_row}

        def commit(a, e, its):
            """Before the chunk ``a:e`` is committed: its refinement counted, the resume state updated."""
            if its is not None and its.any():
                refined["frames"] += int(np.count_nonzero(its))
                refined["iterations"] += int(its.sum())
            if hasattr(w, "state"):
                tail = d[max(0, e - LOOKAHEAD) : e]
                w.state = {"d_tail": [None if np.isnan(x) else float(x) for x in tail], "refined": dict(refined)}

        counts = (lambda a, e: solver.counts(d, a, e)) if refine_on else None
        starts = list(range(start, T, size))
        if progress is not None:
            progress(start, T, 0.0)  # where this run begins (a resumed run: the frames already written)
        if distributed:
            timings["dask"] = run_chunks(w, solver, starts, size, T, path, faces, W, keys_of, d, counts=counts,
                                         lookahead=LOOKAHEAD, on_commit=commit, progress=progress, t0=t0,
                                         workers=workers, scheduler=scheduler)
        else:
            pending = deque()
            for a in starts:
                e = min(a + size, T)
                Vs = np.asarray(lazy.read(a, e), np.float64)
                outc, d[a:e] = solver.solve(a, Vs, W[a:e], keys_of(a, e), rhs=kept)
                pending.append((a, e, Vs, outc))
                del Vs, outc
                while pending and (counts is None or pending[0][1] + LOOKAHEAD <= e or e == T):
                    pa, pe, pV, po = pending.popleft()
                    its = None if counts is None else counts(pa, pe)
                    if its is not None and its.any():
                        solver.refine(pV, po, its)
                    commit(pa, pe, its)
                    w.append(po)
                    del pV, po
                    log.info("pass 2: frames %d-%d of %d written, %d refined (%d iterations)", pa, pe, T,
                             0 if its is None else int(np.count_nonzero(its)), 0 if its is None else int(its.sum()))
                    if progress is not None:
                        progress(pe, T, time.perf_counter() - t0)
    W.close()
    if kept is not None:
        kept.close()
    timings["reconstruction"] = time.perf_counter() - t0
    timings["reconstruction_cpu"] = time.process_time() - c0  # this process's CPU (all its threads)
    timings["total"] = time.perf_counter() - t_all
    return {"frames": T, "vertices": n, "keyframes": frames, "frames_reconstructed": int(todo_all.sum()),
            "chunk_frames": size, "max_constraint_error": err,
            "keyframe_starts": {str(keep[int(k)]): v for k, v in ed.keyframe_starts.items()},
            "handle_paths": "rotations" if paths is not None else "curve", "handle_paths_reason": reason,
            "refined": refined, "refine_limit": limit, "resumed_from": start, "moved_vertices": int(ids.size),
            "kept_rhs_bytes": 0 if kept is None else kept.T * kept.row,
            "kept_rhs_spilled": kept is not None and kept.spilled,
            "streamed_solver": dict(ed.stream_overrides),
            # refine.repair_folds needs the frames around a fold at once: keyframes only when streamed
            "fold_repair": "keyframes", "timings": timings, "output": [str(p) for p in w.files]}


def eta_line(done: int, total: int, seconds: float, start: int = 0) -> str:
    """``"edit: 120/1000 frames, 3.2 frames/s, ETA 4m35s"`` (what ``meshseq edit --stream`` prints per chunk);
    ``start``: frames already there when this run began (a resumed run's rate counts its own frames)."""
    rate = (done - start) / seconds if seconds > 0 else 0.0
    left = (total - done) / rate if rate > 0 else float("nan")
    eta = f"{int(left // 60)}m{int(left % 60):02d}s" if np.isfinite(left) else "?"
    return f"edit: {done}/{total} frames, {rate:.1f} frames/s, ETA {eta}"
