"""A streamed edit: read, solve and write chunk by chunk, for sequences bigger than memory (issue 13).

:func:`stream_edit` does what :meth:`Editor.propagate <meshseq.spacetime.editor.Editor.propagate>`
does for a spec with handles and keyframes, with memory bounded by one chunk of frames, the
factorization and a few ``(T, k, 3)`` arrays of the constrained vertices (``k`` = handle and anchor
vertices), not by the number of frames:

1. one pass over the input gathers what the per-frame stage needs from the whole sequence and
   is small: the vertex sample of the root frames and the constrained vertices of every frame;
2. the keyframes are solved by an :class:`Editor` built on the keyframe frames (and frame 0) only,
   so their solutions are the Editor's own;
3. handle trajectories, keyframe rotation logs and keyframe weights are computed as
   ``propagate`` computes them, from the Editor's building blocks (:mod:`.rigid`, :mod:`.trajectory`,
   :mod:`.interpolation`, :mod:`.reconstruct`, :mod:`._kernels`);
4. a second pass reads each chunk, reconstructs its frames with the one factorization and appends
   them to an appending writer (:func:`meshseq.streaming.open_writer`): zarr, PC2, MDD, OBJ sequence.

The result equals ``propagate`` to round-off (tested).  Not streamed yet: the report's quality and
distortion series (the streamed report has counts, constraint errors at keyframes and timings),
the ``§4`` modes (advanced spec sections are refused), ``--resume`` and Dask.  ``docs/scale.md``.
"""

from __future__ import annotations

import time
import warnings
from typing import Callable

import numpy as np

from ..core.errors import UsageError
from ..core.sequence import MeshSequence, MeshWarning
from .editor import Editor
from .handles import HandleTarget, select_handles
from .interpolation import key_weights
from .reconstruct import batched_local_frames
from .rigid import from_root, rigid_fit, to_root
from .spec import load_spec
from .trajectory import apply_trajectories, handle_motion, handle_trajectories

__all__ = ["stream_edit", "stream_cli", "eta_line"]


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
    """An Editor on frame 0 and the keyframes only; returns ``(editor, frames kept, keyframes, influences)``."""
    T = lazy.n_frames
    handles = select_handles(spec.handles, _SelectView(lazy))
    kfs = []
    for i, kf in enumerate(spec.keyframes):
        if kf.frame >= T:
            from ..core.errors import SpecError

            raise SpecError(f"expected a frame in 0..{T - 1}, got {kf.frame}", key=f"keyframes[{i}].frame")
        kfs.append(kf)
    keep = sorted({0} | {int(kf.frame) for kf in kfs})
    small = MeshSequence(np.stack([np.asarray(lazy.frame(f), np.float64) for f in keep]), lazy.faces,
                         fps=lazy.fps, name=lazy.name, groups=lazy.groups, _validated=True)
    kw = spec.solver.model_dump()
    if kw.get("control_mesh") is not None:
        raise UsageError("a streamed edit does not take solver.control_mesh yet (docs/scale.md)")
    kw.update({k: v for k, v in options.items() if not (k == "control_mesh" and v is None)})
    kw.pop("control_mesh", None)
    # the in-memory defaults place moved handles along the propagated rotations and refine frames by
    # their excess distortion, both smoothed over the whole clip; the streamed edit does not have those
    # passes yet, so it runs eq. (5) handle paths without adaptive refinement and says so
    unstreamed = {k: v for k, v in (("handle_paths", "curve"), ("refine_target", 0.0), ("volume", "none"))
                  if kw.get(k, v) != v}
    if unstreamed:
        warnings.warn(MeshWarning(
            "the streamed edit runs " + ", ".join(f"{k} = {v!r}" for k, v in unstreamed.items())
            + " (the in-memory edit's " + ", ".join(f"{k} = {kw[k]!r}" for k in unstreamed)
            + " are not streamed yet; see docs/scale.md): in-between frames may be more distorted"))
        kw.update(unstreamed)
    ed = Editor(small, handles, **kw)
    ed.stream_overrides = unstreamed
    pos = {f: i for i, f in enumerate(keep)}
    influences = {}
    for kf in kfs:
        targets = {name: HandleTarget.from_spec(t) for name, t in kf.handles.items()}
        ed.set_keyframe(pos[int(kf.frame)], targets)  # influence is used by the weights below, in real frames
        influences[int(kf.frame)] = None if kf.influence is None else tuple(kf.influence)
    return ed, keep, pos, influences


def stream_edit(inp, spec, out, chunk_frames: int | None = None, progress: Callable | None = None,
                overwrite: bool = True, inputs=(), overwrite_hint: str = "pass overwrite=True",
                writer_options: dict | None = None, **options) -> dict:
    """Edit a sequence from a spec, reading and writing chunk by chunk.

    Parameters
    ----------
    inp : str, Path, LazySequence or MeshSequence
        The input (a path is opened with :func:`meshseq.streaming.open_sequence`: zarr, PC2, MDD and OBJ
        sequences are read on demand).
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
        Passed to the writer (``float32=False`` for a float64 zarr store, ``chunk_frames`` ...).
    **options
        Solver overrides as for :func:`meshseq.edit` (``weights``, ``iterations`` ...).

    Returns
    -------
    dict
        A report: ``frames``, ``vertices``, ``keyframes``, ``frames_reconstructed``, ``chunk_frames``,
        ``max_constraint_error`` (handles at keyframes, absolute), ``timings``.
    """
    from ..streaming import LazySequence, as_frames, open_sequence, open_writer

    t_all = time.perf_counter()
    lazy = inp if isinstance(inp, LazySequence) else (as_frames(inp) if isinstance(inp, MeshSequence) else open_sequence(inp))
    spec = load_spec(spec)
    if spec.has_advanced():
        raise UsageError("a streamed edit takes handles and keyframes only; the advanced sections are not streamed yet")
    T, n, F = lazy.n_frames, lazy.n_vertices, lazy.faces
    timings = {}

    t0 = time.perf_counter()
    ed, keep, pos, influences = _editor_on_keyframes(lazy, spec, options)
    if not ed.keyframes:
        raise UsageError("a streamed edit needs at least one keyframe")
    sys_ = ed.system
    con = sys_.constrained
    timings["factor"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    small_kf = ed.keyframes
    sols = ed._canonical_solutions(small_kf)
    frames = [keep[i] for i in small_kf]  # real frame numbers, ascending
    Uk = np.stack([s.U for s in sols])
    Rk = np.stack([s.R for s in sols])
    Vk = ed.seq.vertices[small_kf]
    timings["keyframes"] = time.perf_counter() - t0
    C, reached = key_weights(T, [(f, influences[f]) for f in frames], ed.outside)
    kf_idx = np.asarray(frames, dtype=np.int64)
    moving = np.any(Uk != Vk, axis=(1, 2))
    reached = reached & np.any(C[:, moving] != 0.0, axis=1)
    _, cat, ids, sl = ed._moved_handles(Uk, Vk)
    local_translation = ed.propagation == "local_translation"
    key_row = {int(f): k for k, f in enumerate(frames)}

    # pass 1: per frame, what the trajectories need from the whole sequence -- root frames (a rigid fit of a
    # vertex sample to frame 0) and, per moved handle, its centroid and rigid fit: (T, h) numbers, not (T, k)
    t0 = time.perf_counter()
    stride = ed._root_stride()  # the sample Editor._root_frames fits (ed.seq has the input's vertices)
    V0 = ed.seq.vertices[0]
    sub0 = V0[::stride]
    h = len(sl)
    A, b = np.empty((T, 3, 3)), np.empty((T, 3))
    c_hat, H = np.empty((T, h, 3)), np.empty((T, h, 3, 3))
    size = int(chunk_frames or lazy.chunk_frames)
    for a in range(0, T, size):
        V = np.asarray(lazy.read(a, min(a + size, T)), np.float64)
        e = a + V.shape[0]
        subc = V[:, ::stride]
        A[a:e], b[a:e] = rigid_fit(np.broadcast_to(sub0, subc.shape), subc)
        if a == 0:
            A[0], b[0] = np.eye(3), 0.0  # as root_frames
        if h and not local_translation:
            c_hat[a:e], H[a:e] = handle_motion(to_root(V[:, ids], A[a:e], b[a:e]), sl, P0=V0[ids])
        del V, subc
    timings["gather"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if h:
        Pk = to_root(Uk[:, ids], A[kf_idx], b[kf_idx])
        P_at_keys = to_root(Vk[:, ids], A[kf_idx], b[kf_idx])
        if local_translation:
            D = (Pk - P_at_keys).reshape(len(frames), -1)
        else:
            G, cc = handle_trajectories(c_hat, H, kf_idx, P_at_keys, Pk, C, reached, sl)
    del H

    def constrained(a, V):
        """Positions of the constrained vertices of frames ``a .. a + len(V)`` (edited handles moved)."""
        Uc = V[:, con].copy()
        if not h:
            return Uc
        e = a + V.shape[0]
        P = to_root(V[:, ids], A[a:e], b[a:e])
        if local_translation:
            Pn = P + (C[a:e] @ D).reshape(P.shape)
        else:
            Pn = apply_trajectories(P, G[a:e], cc[a:e], c_hat[a:e], sl)
        W = from_root(Pn, A[a:e], b[a:e])
        for t in range(a, e):
            if not reached[t]:
                W[t - a] = V[t - a][ids]
            if t in key_row:
                W[t - a] = Uk[key_row[t]][ids]
        Uc[:, cat] = W
        return Uc

    keyvals = ed._key_values(Vk, Uk, Rk)
    timings["trajectories_rotations"] = time.perf_counter() - t0

    # pass 2: read, reconstruct, write
    t0 = time.perf_counter()
    is_key = np.zeros(T, bool)
    is_key[kf_idx] = True
    step = ed._chunk()
    done = 0
    n_rec = 0
    err = 0.0
    with open_writer(out, lazy, T, overwrite=overwrite, inputs=inputs, overwrite_hint=overwrite_hint,
                     **(writer_options or {})) as w:
        size = int(chunk_frames or getattr(w, "chunk_frames", None) or lazy.chunk_frames)
        for a in range(0, T, size):
            Vs = np.asarray(lazy.read(a, min(a + size, T)), np.float64)
            Uc = constrained(a, Vs)
            outc = Vs.copy()
            for t in range(a, a + Vs.shape[0]):
                if is_key[t]:
                    err = max(err, float(np.abs(Uk[key_row[t]][con] - Uc[t - a]).max()) if con.size else 0.0)
                    outc[t - a] = Uk[key_row[t]]
            todo = np.flatnonzero(reached[a : a + Vs.shape[0]] & ~is_key[a : a + Vs.shape[0]])
            todo = sys_.order_frames(Vs, todo)  # cotan: repeated shapes of the chunk together (as propagate does)
            for s in range(0, todo.size, step):
                loc = todo[s : s + step]
                if loc[-1] - loc[0] + 1 == loc.size:
                    loc = slice(int(loc[0]), int(loc[-1]) + 1)
                glob = loc + a if not isinstance(loc, slice) else slice(loc.start + a, loc.stop + a)
                if ed.propagation == "displacement":
                    vals = (C[glob] @ keyvals).reshape(-1, n, 3)
                    Fr = batched_local_frames(Vs[loc], F, sys_.rings)
                    outc[loc] = Vs[loc] + np.einsum("bnac,bnc->bna", Fr, vals)
                else:
                    U = sys_.solve_propagated(Vs[loc], C[glob], keyvals, Uc[loc])
                    if ed.refine_iterations:
                        U = sys_.refine(Vs[loc], U, ed.refine_iterations)
                    outc[loc] = U
            n_rec += int(todo.size)
            w.append(outc)
            done += Vs.shape[0]
            del Vs, outc
            if progress is not None:
                progress(done, T, time.perf_counter() - t0)
    timings["reconstruction"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    return {"frames": T, "vertices": n, "keyframes": frames, "frames_reconstructed": n_rec,
            "chunk_frames": size, "max_constraint_error": err, "keyframe_starts": {str(keep[int(k)]): v for k, v in ed.keyframe_starts.items()},
            "streamed_solver": dict(ed.stream_overrides), "timings": timings, "output": [str(p) for p in w.files]}


def eta_line(done: int, total: int, seconds: float) -> str:
    """``"edit: 120/1000 frames, 3.2 frames/s, ETA 4m35s"`` (what ``meshseq edit --stream`` prints per chunk)."""
    rate = done / seconds if seconds > 0 else 0.0
    left = (total - done) / rate if rate > 0 else float("nan")
    eta = f"{int(left // 60)}m{int(left % 60):02d}s" if np.isfinite(left) else "?"
    return f"edit: {done}/{total} frames, {rate:.1f} frames/s, ETA {eta}"


def stream_cli(inp: str, spec, out, faces=None, up=None, chunk_frames=None, force: bool = False, inputs=()) -> dict:
    """``meshseq edit --stream``: :func:`stream_edit` with a progress line (frames, rate, ETA) per chunk on stderr."""
    import sys

    from ..cli.common import is_point_cache, state
    from ..streaming import open_sequence

    lazy = open_sequence(inp, faces=faces if is_point_cache(inp) else None)
    if up is not None:
        lazy = lazy.replace(up=up)

    def show(done, total, seconds):
        if not state.quiet:
            print(eta_line(done, total, seconds), file=sys.stderr, flush=True)

    return stream_edit(lazy, spec, out, chunk_frames=chunk_frames, progress=show, overwrite=force, inputs=inputs,
                       overwrite_hint="use --force")
