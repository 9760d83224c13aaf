"""Refinement where it is needed (``solver.refine_target``, default :data:`REFINE_TARGET`).

After reconstruction, every edited in-between frame's distortion is estimated (eq. 2 on a sample of
one-rings, :func:`meshseq.spacetime.quality.sampled_distortion`) and compared with the keyframes'
largest.  A frame above ``target`` times that gets ALS iterations (handles held; warm-started from
its reconstruction, whose rotations are the propagated ones), as many as its excess asks for at the
convergence rate measured on the real sequences (about 13 % less distortion per iteration), at most
:data:`REFINE_MAX`.  So that a refined frame does not stand out from its unrefined neighbours (jitter),
the counts are spread in time: a frame gets at least ``k_s - RAMP * |s - t|`` iterations for every
frame ``s`` that needed ``k_s``.  Frames already within the target cost one distortion estimate.

Fold repair (:func:`repair_folds`, last step of the keyframe solves and of the refinement): ALS from a
linear start settles, near a handle moved far, into local minima of eq. (2) where a few triangles turn
over (crane, hand raised 0.25: 21 at the wrist; more iterations or a gradual move of the handle make it
worse, 29 after 100 iterations).  There the fitted rotations change abruptly from one vertex to the next.
For every frame with folded triangles, the rotations of the vertices within :data:`FOLD_RING` rings of
them are smoothed (:data:`FOLD_PASSES` passes of one-ring averaging projected on SO(3)) and the frame is
solved again with its handles held; repeated up to :data:`FOLD_ROUNDS` times until :data:`FOLD_PATIENCE` rounds
in a row remove no fold, and a keyframe keeps its round with the fewest folds, a chunk of in-between frames
the round with the fewest folds over its frames (all its frames from that round, so neighbours match; an
unrepairable fold is left as it came instead of spread to the frames around it: elephant 1 fold in 1 frame,
formerly 5 frames).  Which folded triangles the input flips itself is asked of the folded ones only, once per
frame and triangle (formerly of every triangle of every repaired frame: half of the crane repair's time).  Measured on the crane keyframe 60: 21 folds -> 0 in 5
rounds, distortion 1.88e-3 -> 1.62e-3 (lower: a smooth rotation field there is the better minimum).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..rotations import fit_rotations
from .quality import folded_mask, sampled_distortion, unstable_faces

__all__ = ["iteration_counts", "repair_folds", "REFINE_TARGET", "REFINE_MAX", "RAMP", "FOLD_RING", "FOLD_PASSES",
           "FOLD_ROUNDS"]

#: in-between frames are refined down towards this multiple of the keyframes' largest distortion
REFINE_TARGET = 1.2
#: at most this many ALS iterations per frame
REFINE_MAX = 8
#: iterations lost per frame of distance from a frame that needed them
RAMP = 2
#: fold repair: rotations are smoothed within this many rings of a folded triangle's vertices
FOLD_RING = 3
#: fold repair: one-ring averaging passes of the rotations per round
FOLD_PASSES = 10
#: fold repair: at most this many smoothing + solve rounds per frame
FOLD_ROUNDS = 6
#: fold repair: stop after this many rounds in a row that removed no fold
FOLD_PATIENCE = 2
#: fold repair of a sequence: a frame within this many frames of a folded one is smoothed with it
FOLD_WINDOW = 3
#: distortion kept per ALS iteration (measured: cow, horse, crane in-between frames, 0.85 - 0.9)
RATE = 0.87


def iteration_counts(d: np.ndarray, frames: np.ndarray, limit: float, T: int, kmax: int = REFINE_MAX) -> np.ndarray:
    """ALS iterations ``(T,)`` for frames ``frames`` with estimated distortions ``d`` (the rest 0), spread
    over neighbours by :data:`RAMP`; ``limit`` is the distortion aimed at."""
    need = np.zeros(T, np.int64)
    if limit <= 0:
        return need
    with np.errstate(divide="ignore"):
        k = np.ceil(np.log(np.maximum(d, 1e-300) / limit) / np.log(1.0 / RATE))
    need[frames] = np.clip(np.where(d > limit, k, 0), 0, kmax).astype(np.int64)
    out = need.copy()
    for s in np.flatnonzero(need):
        reach = int(need[s] // RAMP)
        lo, hi = max(0, s - reach), min(T, s + reach + 1)
        t = np.arange(lo, hi)
        out[lo:hi] = np.maximum(out[lo:hi], need[s] - RAMP * np.abs(t - s))
    keep = np.zeros(T, bool)
    keep[frames] = True
    return np.where(keep, out, 0)


def refine_where_needed(system, Vs: np.ndarray, out: np.ndarray, todo: np.ndarray, key_frames: np.ndarray,
                        target: float, step: int, sample_ids: np.ndarray, estimates: np.ndarray | None = None) -> dict:
    """Refine frames of ``out`` in place; returns ``{"iterations": (T,) counts, "limit": distortion aimed at,
    "fold_repaired": frames changed by the fold repair, "folds_left": (T,), "repair_seconds": its wall time}``.

    ``estimates (T,)``: the sampled distortions of every frame when the caller has them already (the
    report's quality accumulator measures them on the same sample)."""
    T = Vs.shape[0]
    rings = system.rings
    if estimates is not None:
        dk = float(estimates[key_frames].max()) if len(key_frames) else 0.0
        d = estimates[todo]
    else:
        dk = float(sampled_distortion(Vs[key_frames], out[key_frames], rings, sample_ids).max()) if len(key_frames) else 0.0
        d = np.empty(todo.size)
        for s in range(0, todo.size, step):
            ts = todo[s : s + step]
            d[s : s + ts.size] = sampled_distortion(Vs[ts], out[ts], rings, sample_ids)
    limit = target * dk
    its = iteration_counts(d, todo, limit, T)
    for k in np.unique(its[its > 0]):
        fr = np.flatnonzero(its == k)
        for s in range(0, fr.size, step):
            ts = fr[s : s + step]
            out[ts] = system.refine(Vs[ts], out[ts], int(k))
    t0 = time.perf_counter()
    repaired, left = _repair_frames(system, Vs, out, np.asarray(todo, np.int64), step)
    # a repaired frame counts as refined (the report's refined_frames; the caller measures it again)
    its[repaired] = np.maximum(its[repaired], 1)
    return {"iterations": its, "limit": limit, "fold_repaired": repaired, "folds_left": left,
            "repair_seconds": time.perf_counter() - t0}


def _repair_frames(system, Vs: np.ndarray, out: np.ndarray, frames: np.ndarray, step: int):
    """:func:`repair_folds` on ``out[frames]`` in place, against the folds beyond the input's
    (``folded_faces.beyond_input``); returns the frames changed and the folds left per frame ``(T,)``.

    Frames are tested for folds first (every triangle, one pass); whether the input itself flips a folded
    triangle nearby (:func:`.quality.unstable_faces`) is asked of the folded triangles only, so a sequence
    without folds costs one normal test per triangle and frame."""
    F = system.F
    T = Vs.shape[0]
    changed, left = [], np.zeros(T, np.int64)
    # whether the input flips a triangle near frame t, asked once per (frame, triangle) folded at some round
    known = np.zeros((T, F.shape[0]), bool)
    unstable = np.zeros((T, F.shape[0]), bool)

    def folds(ts, X):
        """Triangles of frames ``ts`` folded in ``X (len(ts), n, 3)`` that the input does not flip nearby."""
        fm = folded_mask(Vs[ts], X, F)
        for r in np.flatnonzero(fm.any(axis=1)):
            t = ts[r]
            f = np.flatnonzero(fm[r] & ~known[t])
            if f.size:
                unstable[t, f] = unstable_faces(Vs, F[f], [t])[0]
                known[t, f] = True
            fm[r] &= ~unstable[t]
        return fm

    folded = np.zeros((T, F.shape[0]), bool)
    for s in range(0, frames.size, step):
        ts = frames[s : s + step]
        folded[ts] = folds(ts, out[ts])
    if not folded.any():
        return np.zeros(0, np.int64), left
    # seeds: the folds of the frames within FOLD_WINDOW (edited frames), so that neighbours move together
    seeds = folded.copy()
    hit = np.zeros(T, bool)
    hit[frames] = True
    for d in range(1, FOLD_WINDOW + 1):
        seeds[d:] |= folded[:-d] & hit[d:, None]
        seeds[:-d] |= folded[d:] & hit[:-d, None]
    act = frames[seeds[frames].any(axis=1)]

    for s in range(0, act.size, step):
        ts = act[s : s + step]
        U, _, cnt = repair_folds(system, Vs[ts], out[ts], lambda rows, X, ts=ts: folds(ts[rows], X), seeds=seeds[ts])
        diff = np.any(U != out[ts], axis=(1, 2))
        out[ts[diff]] = U[diff]
        changed.append(ts[diff])
        left[ts] = cnt
    return (np.concatenate(changed) if changed else np.zeros(0, np.int64)), left


def _ring_matrix(rings, n: int) -> sp.csr_matrix:
    """One-ring adjacency plus the identity, ``(n, n)`` csr of ones."""
    indptr, indices = rings
    A = sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(n, n))
    return (A + sp.eye(n, format="csr")).tocsr()


def repair_folds(system, Vs: np.ndarray, Us: np.ndarray, folds, R: np.ndarray | None = None,
                 rounds: int = FOLD_ROUNDS, seeds: np.ndarray | None = None, ring: int = FOLD_RING) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Unfold frames ``Us (B, n, 3)`` (rest ``Vs``) by smoothing their rotations near folded triangles.

    ``folds(rows, U) -> (len(rows), m) bool`` marks the folded triangles of frames ``rows`` given their
    positions ``U``; ``R (B, n, 3, 3)``: rotations that reproduce ``Us`` (kept for frames left as they are).
    ``seeds (B, m) bool``: triangles whose neighbourhoods are smoothed in every round besides the current
    folds (a sequence passes the folds of neighbouring frames, so that consecutive frames get the same
    treatment); with seeds, every frame with a seed goes through the same rounds (no per-frame best).
    ``ring``: rings of smoothing around a fold.
    Returns ``(U, R, folds_left)``: new arrays (``R`` None when it was), the rotations of each frame's last
    global step, and the folded triangles left per frame.  Constrained vertices stay where ``Us`` has them."""
    U = Us.copy()
    R = None if R is None else R.copy()
    B, n = U.shape[:2]
    con = system.constrained
    mask = folds(np.arange(B), U)
    best = mask.sum(axis=1)
    coherent = seeds is not None
    seeds = mask if seeds is None else seeds | mask
    rows = np.flatnonzero(seeds.any(axis=1))
    if rows.size == 0 or rounds <= 0 or not best.any():
        return U, R, best
    A = _ring_matrix(system.rings, n)
    F = system.F
    cur = U[rows]
    cur_mask = seeds[rows]
    stall = 0 if coherent else np.zeros(rows.size, np.int64)
    for _ in range(int(rounds)):
        Rr = system.rotations(Vs[rows], cur)
        for b in range(rows.size):
            m = np.zeros(n)
            m[F[cur_mask[b]].ravel()] = 1.0
            for _ in range(ring):
                m = A @ m
            reg = np.flatnonzero(m)
            if reg.size == 0:
                continue
            Rb, Ar = Rr[b], A[reg]
            for _ in range(FOLD_PASSES):
                Rb[reg] = fit_rotations((Ar @ Rb.reshape(n, 9)).reshape(-1, 3, 3))
        cur = system.solve(Vs[rows], Rr, cur[:, con])
        now = folds(rows, cur)
        cnt = now.sum(axis=1)
        before = best[rows].copy()
        # a sequence keeps the round with the fewest folds over its frames (all frames from the same
        # round: consecutive frames get the same treatment); a keyframe its own best round
        better = np.full(rows.size, cnt.sum() < before.sum()) if coherent else cnt < before
        U[rows[better]] = cur[better]
        if R is not None:
            R[rows[better]] = Rr[better]
        best[rows[better]] = cnt[better]
        # stop after FOLD_PATIENCE rounds in a row that removed no fold (e.g. a triangle the input itself
        # folds against its neighbours); a flat round is often followed by progress (crane: 21, 3, 3, 1, 1, 0)
        if coherent:
            stall = stall + 1 if cnt.sum() >= before.sum() else 0
            if not cnt.any() or stall >= FOLD_PATIENCE:
                break
            cur_mask = cur_mask | now
        else:
            stall = np.where(cnt < before, 0, stall + 1)
            left = (cnt > 0) & (stall < FOLD_PATIENCE)
            if not left.any():
                break
            rows, cur, cur_mask, stall = rows[left], cur[left], now[left], stall[left]
    return U, R, best
