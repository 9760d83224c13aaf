"""The one seam between the advanced modes and the spacetime :class:`~meshseq.spacetime.Editor`.

Every mode reduces to: a (possibly transformed) input sequence, named handles,
and per frame a target pose (centroid position, rotation about the centroid
relative to the input at that frame) for some handles.  :func:`solve_targets`
hands that to the spacetime solver and returns the edited sequence and its report,
in one of two ways (``keys``):

- ``"propagate"`` (the default; paper §3 with the mode's handle trajectories): only a few of the
  target frames become keyframes (:func:`propagation_keys`: the first and last, the frames a mode
  names, e.g. where a footprint begins and ends, the peaks of the edit's non-rigid part
  (:func:`edit_demand`), and one at least every :data:`KEY_SPACING` frames); they are solved by the
  Editor's keyframe solver (``keyframe_method``, ALS by default), the per-vertex rotations are
  interpolated from them to every other frame (§3 steps 2-3) and each other frame is solved by
  eq. (1) with the mode's own handle positions at that frame as its boundary condition (§3.3 with
  the trajectories the mode made instead of eq. (5)), then refined where its distortion is high,
  as the Editor does; an in-between frame still far more distorted than every keyframe becomes one
  (:func:`rekey_frames`), and the keyframes go through the in-between frames' local fold repair too;
- ``"every"``: every target frame is a keyframe, solved on its own by the keyframe ALS (what the
  modes did before; slower, and the independent solves jitter).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.ndimage import maximum_filter1d

from ..core.errors import UsageError
from ..spacetime._clock import Clock
from ..spacetime.editor import Editor
from ..spacetime.handles import HandleTarget
from ..spacetime.interpolation import key_weights
from ..spacetime.options import EditorOptions
from ..spacetime.propagation import key_values
from ..spacetime.quality import folded_mask, unstable_faces
from ..spacetime import refine as _refine  # its local fold repair, run on the keyframes here too
from ..spacetime.report import build_report
from .transforms import similarity_fit

__all__ = ["solve_targets", "editor_options", "propagation_keys", "rekey_frames", "KEY_SPACING", "REKEY_ABOVE",
           "REKEY_ROUNDS", "KEY_FOLDS_MAX", "KEYS", "DEFAULT_KEYS"]

#: the largest gap between two keyframes of a propagated mode solve (frames)
KEY_SPACING = 8
#: an in-between frame whose distortion (after the refinement) is above this multiple of the keyframes'
#: largest becomes a keyframe too (:func:`rekey_frames`), and the propagation runs again
REKEY_ABOVE = 1.4
#: how many times the propagation may run again with more keyframes (0: never)
REKEY_ROUNDS = 1
#: keyframes with folded triangles (beyond the input's) go through the local fold repair when they have at most
#: this many (the horse collapse's 53 are; its 48-frame variant's 859 are not)
KEY_FOLDS_MAX = 200
#: the ways :func:`solve_targets` turns targets into a solve
KEYS = ("propagate", "every")
#: the way used when a caller gives none (the benchmark ``benchmarks/bench_modes.py`` switches it to compare)
DEFAULT_KEYS = "propagate"


def editor_options(options) -> "EditorOptions":
    """``options`` as an :class:`~meshseq.spacetime.options.EditorOptions` (a record, a dict of option
    names or None: the defaults); every option reaches the Editor, an unknown name is a UsageError."""
    if isinstance(options, EditorOptions):
        return options
    return EditorOptions.from_dict(options)


def propagation_keys(frames, must=(), spacing: int = KEY_SPACING, demand=None) -> np.ndarray:
    """Keyframes among the target ``frames``: the first, the last, those of ``must`` that have
    targets, the peaks of ``demand`` and more (evenly spread) wherever two of them are more than
    ``spacing`` frames apart.

    ``demand`` (T,): how far each frame's targets are from a rigid motion of the input's handles
    (:func:`edit_demand`); its peaks (the largest value within ``spacing // 2`` frames, above a quarter
    of the largest) become keyframes, so the frames between keyframes ask less of the
    propagated rotations than the keyframes next to them.

    >>> propagation_keys(range(20), must=[5]).tolist()
    [0, 5, 12, 19]
    >>> d = np.zeros(20); d[9] = 1.0
    >>> propagation_keys(range(20), demand=d).tolist()
    [0, 4, 9, 14, 19]
    """
    fr = np.unique(np.asarray(list(frames), np.int64))
    if fr.size == 0:
        return fr
    have = set(fr.tolist())
    keys = {int(fr[0]), int(fr[-1])} | {int(f) for f in must if int(f) in have}
    if demand is not None:
        d = np.full(max(int(fr[-1]) + 1, len(demand)), -np.inf)
        d[fr] = np.asarray(demand, float)[fr]
        top = float(d[fr].max())
        local = maximum_filter1d(d, size=2 * max(1, spacing // 2) + 1, mode="constant", cval=-np.inf)
        if top > 0:
            keys |= {int(f) for f in fr[(d[fr] >= 0.25 * top) & (d[fr] >= local[fr])]}
    keys = sorted(keys)
    out = [keys[0]]
    for a, b in zip(keys[:-1], keys[1:]):
        gap = b - a
        if gap > spacing:
            k = -(-gap // spacing)  # pieces
            for j in range(1, k):
                f = a + round(j * gap / k)
                cand = fr[(fr > out[-1]) & (fr < b)]
                if cand.size:
                    out.append(int(cand[np.argmin(np.abs(cand - f))]))
        out.append(b)
    return np.unique(np.asarray(out, np.int64))


def rekey_frames(distortion, key_frames, frames, above: float | None = None,
                 spacing: int = KEY_SPACING) -> np.ndarray:
    """In-between frames to make keyframes: those of ``frames`` whose ``distortion (T,)`` is above ``above``
    (default :data:`REKEY_ABOVE`) times the keyframes' largest and the largest within ``spacing // 2`` frames
    (one new keyframe per bump).

    Why: the keys are chosen before the solve, from how far the targets are from a rigid motion
    (:func:`edit_demand`), which does not always find the frames the solve finds hardest.  A mode gives
    every frame its targets, so a frame whose propagated solution is much more distorted than every
    keyframe's can simply be solved as one (the Gaussian filter of the elastic cow: frames 152 and 160,
    1.53x the keyframes' largest; keyed, 0.99x: their ALS solutions are 11 % less distorted than the
    propagated ones, the rest is that the hardest frames are keyframes now).

    >>> d = np.full(20, 1.0); d[[0, 10, 19]] = 1.0; d[13] = 1.6; d[14] = 1.5
    >>> rekey_frames(d, [0, 10, 19], np.arange(20)).tolist()
    [13]
    """
    above = REKEY_ABOVE if above is None else float(above)
    d = np.asarray(distortion, float)
    kf = np.asarray(key_frames, np.int64)
    fr = np.setdiff1d(np.asarray(frames, np.int64), kf)
    if kf.size == 0 or fr.size == 0:
        return np.zeros(0, np.int64)
    dk = float(d[kf].max())
    if not dk > 0:
        return np.zeros(0, np.int64)
    inb = np.full(d.shape, -np.inf)
    inb[fr] = d[fr]
    local = maximum_filter1d(inb, size=2 * max(1, spacing // 2) + 1, mode="constant", cval=-np.inf)
    return fr[(d[fr] > above * dk) & (d[fr] >= local[fr])]


def edit_demand(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``(T,)`` RMS distance of the handle targets ``X`` from the best rigid motion of the input's
    handle vertices ``P`` (both ``(T, k, 3)``) per frame: the part of an edit that must deform the mesh."""
    out = np.zeros(len(P))
    for t in range(len(P)):
        _, R, tr = similarity_fit(P[t], X[t], scale=False)
        out[t] = np.sqrt(((P[t] @ R.T + tr - X[t]) ** 2).sum(1).mean())
    return out


def _handle_target(p, R):
    return HandleTarget(position=np.asarray(p, float), rotation=None if R is None else np.asarray(R, float))


def solve_targets(seq, handles: dict, targets: dict, options: dict | None = None, progress=None,
                  keys: str | None = None, must=()):
    """Solve the sequence with the handles at ``targets`` (see the module docstring for ``keys``).

    Parameters
    ----------
    seq : MeshSequence
        The sequence the Editor edits (the original, or a rigidly transformed one).
    handles : dict of str to (k,) int
    targets : dict of int to dict of str to (position, rotation)
        ``position`` (3,) is the absolute handle-centroid target, ``rotation`` (3, 3)
        (or None, solved) the rotation about the centroid relative to ``seq`` at that frame.
    options : EditorOptions or dict, optional
        The Editor's options (:func:`editor_options`).
    keys : {"propagate", "every"}, optional
        Default :data:`DEFAULT_KEYS`.  ``propagate``: a few keyframes, the other frames propagated with the targets as their
        boundary conditions; ``every``: every target frame a keyframe.  A target whose rotation is
        to be solved (None) on a frame that is not a keyframe has no boundary condition to give, so
        such targets are solved ``every`` way.
    must : iterable of int
        Frames that must be keyframes (``propagate``).

    Returns
    -------
    sequence : MeshSequence
    report : dict
        The Editor's report, with ``advanced_keyframes`` (how many keyframes were solved),
        ``advanced_keys`` (the way) and ``advanced_solve_seconds``.
    """
    keys = DEFAULT_KEYS if keys is None else keys
    if keys not in KEYS:
        raise UsageError(f"keys: expected one of {', '.join(map(repr, KEYS))}, got {keys!r}")
    t0 = time.perf_counter()
    opts = editor_options(options)
    ed = Editor(seq, {k: np.asarray(v, np.int64) for k, v in handles.items()}, options=opts)
    solved = any(R is None for d in targets.values() for _, R in d.values())
    if keys == "every" or solved or len(targets) <= 2:
        for f in sorted(targets):
            ed.set_keyframe(int(f), {name: _handle_target(p, R) for name, (p, R) in targets[f].items()})
        res = ed.propagate(progress=progress) if progress is not None else ed.propagate()
        report = dict(getattr(res, "report", {}) or {})
        out = res.sequence
        keys = "every"
    else:
        out, report = _propagate(ed, targets, must, progress)
    report.setdefault("advanced_solve_seconds", time.perf_counter() - t0)
    report["advanced_keyframes"] = len(report.get("keyframes", targets))
    report["advanced_keys"] = keys
    return out, report


def _propagate(ed: Editor, targets: dict, must=(), progress=None):
    """A few keyframes (:func:`propagation_keys`) by the Editor's keyframe solver, every other target
    frame by eq. (1) with the propagated rotations and the targets as boundary conditions, then the
    Editor's own step 5 and refinement (:meth:`Editor.reconstruct`, given these boundary conditions and
    no rotation paths)."""
    t_all = time.perf_counter()
    seq = ed.seq
    Vs, F = seq.vertices, seq.faces
    T = Vs.shape[0]
    timings: dict = {}
    t = time.perf_counter()
    sys_ = ed.system
    con = sys_.constrained
    timings["factor"] = time.perf_counter() - t
    # the boundary conditions: every handle where its target puts it, held where a frame has none
    t = time.perf_counter()
    Uc_all = Vs[:, con].copy()
    rows = {name: np.searchsorted(con, ids) for name, ids in ed.handles.items()}
    for f, d in targets.items():
        for name, (p, R) in d.items():
            P = Vs[f, ed.handles[name]]
            Uc_all[f, rows[name]] = np.asarray(p, float) + (P - P.mean(0)) @ np.asarray(R, float).T
    framed = np.zeros(T, bool)
    framed[list(targets)] = True
    hrows = np.concatenate(list(rows.values()))
    kf = propagation_keys(targets, must, demand=edit_demand(Vs[:, con[hrows]], Uc_all[:, hrows]))
    timings["trajectories"] = time.perf_counter() - t
    first = kf
    clock = Clock()
    out = acc = None
    for rnd in range(1 + REKEY_ROUNDS):
        t = time.perf_counter()
        for f in kf:
            if int(f) not in ed.keyframes:
                ed.set_keyframe(int(f), {name: _handle_target(p, R) for name, (p, R) in targets[int(f)].items()})
        # in one batch, as Editor.propagate solves them (a keyframe already solved is cached), with the
        # rotations of their last global step
        Uk, Rk = ed.keyframe_solutions([int(f) for f in kf])
        Uc = Uc_all.copy()
        Uc[kf] = Uk[:, con]
        C, reached = key_weights(T, [(int(f), None) for f in kf], ed.outside)
        reached &= framed
        timings["keyframes"] = timings.get("keyframes", 0.0) + time.perf_counter() - t
        t = time.perf_counter()
        keyvals = key_values(Vs[kf], Uk, Rk, F, sys_.rings, ed.propagation)
        timings["rotations"] = timings.get("rotations", 0.0) + time.perf_counter() - t
        if out is None:
            # step 5 and the refinement exactly as the Editor runs them, with these boundary conditions
            with clock("reconstruction"):
                out, todo, acc = ed.reconstruct(kf, Uk, C, reached, keyvals, Uc, quality=True, progress=progress,
                                                clock=clock)
            n_todo = int(todo.size)
        else:
            # again only between the new keyframes' neighbours (every other frame's weights are as they were)
            redo = np.zeros(T, bool)
            for f in np.setdiff1d(kf, old):
                i = np.searchsorted(old, f)
                redo[old[i - 1] + 1:old[i]] = True
            refined = None if ed.refined is None else ed.refined.copy()
            with clock("reconstruction"):
                part, _, _ = ed.reconstruct(kf, Uk, C, reached & redo, keyvals, Uc, quality=True, progress=None,
                                            clock=clock)
            out[redo] = part[redo]
            if refined is not None and ed.refined is not None:  # the report counts the frames of both rounds
                refined[redo] = ed.refined[redo]
                ed.refined = refined
            if acc is not None:
                with clock.aside("report"):
                    acc.add(np.flatnonzero(redo), out[redo])
        more = (rekey_frames(acc.distortion, kf, np.flatnonzero(reached)) if acc is not None and rnd < REKEY_ROUNDS
                else np.zeros(0, np.int64))
        if more.size == 0:
            break
        old, kf = kf, np.union1d(kf, more)
    Uc_all = Uc
    if ed.refine_target > 0 and ed.propagation != "displacement":
        # the keyframes too through the in-between frames' local fold repair (.spacetime.refine.LocalRepair,
        # with the frames around them, so that they move together): the keyframe ALS's own repair smooths
        # rotations, which does not undo folds a mode's many constraints force (the gallop's head following
        # the collapsing horse's, hooves held: 53 at keyframe 47 near the held front hoof; this: 0)
        t = time.perf_counter()
        # only keyframes with a few folds: hundreds are not a local fold but an edit the constraints cannot
        # take (the collapse's 48 frames onto the gallop: 859 beyond the input's; the repair left 665 and
        # took 10x the solve's time)
        fm = folded_mask(Vs[kf], out[kf], F, unstable_faces(Vs, F, kf)).sum(axis=1)
        fix = kf[(fm > 0) & (fm <= KEY_FOLDS_MAX)]
        near = np.zeros(T, bool)
        for f in fix:
            near[max(0, f - _refine.FOLD_WINDOW):f + _refine.FOLD_WINDOW + 1] = True
        near &= reached
        near[fix] = True
        changed = (_refine.repair_frames(sys_, Vs, out, np.flatnonzero(near), ed.chunk_size)[0] if fix.size
                   else np.zeros(0, np.int64))
        if changed.size:
            if acc is not None:
                with clock.aside("report"):
                    acc.add(changed, out[changed])
            if ed.refined is not None:
                ed.refined[changed] = np.maximum(ed.refined[changed], 1)
            done = changed if ed.fold_repaired is None else np.union1d(ed.fold_repaired, changed)
            ed.fold_repaired = np.asarray(done, np.int64)
        timings["keyframe_fold_repair"] = time.perf_counter() - t
    timings.update(clock.timings)
    timings["total"] = time.perf_counter() - t_all
    rep = build_report(ed, Vs, out, Uc_all, con, [int(f) for f in kf], reached, timings, n_todo,
                       full=True, quality=acc)
    rep["advanced_rekeyed"] = [int(f) for f in np.setdiff1d(kf, first)]
    return seq.replace(vertices=out, name=seq.name), rep
