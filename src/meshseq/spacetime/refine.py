"""Refinement where it is needed (``solver.refine_target``, default :data:`REFINE_TARGET`).

After reconstruction, every edited in-between frame's distortion is estimated (eq. 2 on a sample of
one-rings, :func:`meshseq.spacetime.quality.sampled_distortion`) and compared with the keyframes'
largest.  A frame above ``target`` times that gets ALS iterations (handles held; warm-started from
its reconstruction, whose rotations are the propagated ones), as many as its excess asks for at the
convergence rate measured on the real sequences (about 13 % less distortion per iteration), at most
:data:`REFINE_MAX`.  So that a refined frame does not stand out from its unrefined neighbours (jitter),
the counts are spread in time: a frame gets at least ``k_s - RAMP * |s - t|`` iterations for every
frame ``s`` that needed ``k_s``.  Frames already within the target cost one distortion estimate.
"""

from __future__ import annotations

import numpy as np

from .quality import sampled_distortion

__all__ = ["iteration_counts", "REFINE_TARGET", "REFINE_MAX", "RAMP"]

#: in-between frames are refined down towards this multiple of the keyframes' largest distortion
REFINE_TARGET = 1.2
#: at most this many ALS iterations per frame
REFINE_MAX = 8
#: iterations lost per frame of distance from a frame that needed them
RAMP = 2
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
    """Refine frames of ``out`` in place; returns ``{"iterations": (T,) counts, "limit": distortion aimed at}``.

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
    return {"iterations": its, "limit": limit}
