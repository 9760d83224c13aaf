"""The edit report: constraint error, shape distortion, temporal smoothness, stage times, counts.

Written by ``meshseq edit --report R.json`` and returned as ``EditResult.report``.
All distances are relative to the bounding-box diagonal of frame 0.
"""

from __future__ import annotations

import numpy as np

from ..core._fileutil import write_json
from .quality import temporal

__all__ = ["build_report", "second_difference", "write_report", "edge_length_change"]


def second_difference(Vs: np.ndarray) -> np.ndarray:
    """Mean second difference ``||v^{t+1} - 2 v^t + v^{t-1}||`` over vertices at frames ``1..T-2``; ``(T,)``
    with ``nan`` at the ends (and everywhere for fewer than 3 frames)."""
    T = Vs.shape[0]
    out = np.full(T, np.nan)
    if T >= 3:
        out[1:-1] = np.linalg.norm(Vs[2:] - 2 * Vs[1:-1] + Vs[:-2], axis=2).mean(axis=1)
    return out


def edge_length_change(V0: np.ndarray, V1: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Relative change of edge lengths ``|e1| / |e0| - 1`` for edges ``E (k, 2)``."""
    l0 = np.linalg.norm(V0[E[:, 1]] - V0[E[:, 0]], axis=1)
    l1 = np.linalg.norm(V1[E[:, 1]] - V1[E[:, 0]], axis=1)
    return l1 / np.maximum(l0, 1e-300) - 1.0


def _nan_to_none(a):
    return [None if not np.isfinite(x) else float(x) for x in a]


def build_report(editor, Vs: np.ndarray, out: np.ndarray, Uc_all: np.ndarray, con: np.ndarray, keyframes,
                 reached: np.ndarray, timings: dict, n_solved: int, full: bool = True, quality=None) -> dict:
    """Report dict of one propagation (see ``docs/edit-spec.md``, "The report").

    ``quality``: the :class:`~meshseq.spacetime.quality.QualityAccumulator` the propagation fed chunk
    by chunk; its distortion series is the report's (no second pass) and its summary the ``quality``
    section.  ``full=False`` leaves out the smoothness series; without ``quality`` the distortion
    series is zero.
    """
    T, n = Vs.shape[:2]
    diag = editor.diagonal
    if con.size:
        err = np.linalg.norm(out[:, con] - Uc_all, axis=2).max(axis=1) / diag
    else:
        err = np.zeros(T)
    # keyframe targets: centroid (and vertices where the rotation is given) of each listed handle
    kerr = {}
    for f in keyframes:
        targets, _ = editor.keyframe(f)
        e = 0.0
        for name, t in targets.items():
            ids = editor._handles[name]
            P = Vs[f, ids]
            c = P.mean(axis=0)
            goal = t.position if t.position is not None else c + (t.translate if t.translate is not None else 0.0)
            e = max(e, float(np.linalg.norm(out[f, ids].mean(axis=0) - goal)))
            if t.rotation is not None or t.translate is None and t.position is None:
                R = np.eye(3) if t.rotation is None else t.rotation
                e = max(e, float(np.linalg.norm(out[f, ids] - (goal + (P - c) @ R.T), axis=1).max()))
        kerr[str(int(f))] = e / diag
    sys_ = editor._system
    dist = quality.distortion.copy() if quality is not None else np.zeros(T)
    qsec = None
    temp = None
    if quality is not None or full:
        temp = temporal(Vs, out)
    if quality is not None:
        qsec = quality.summary(out, keyframes, temp)
    s_in = temp["second"][:, 0] if full else np.full(T, np.nan)
    s_out = temp["second"][:, 1] if full else np.full(T, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = float(np.nanmean(s_out) / np.nanmean(s_in)) if full and T >= 3 and np.nanmean(s_in) > 0 else None
    return {
        "frames": int(T),
        "vertices": int(n),
        "faces": int(editor.seq.n_faces),
        "handles": {name: int(ids.size) for name, ids in editor._handles.items()},
        "keyframes": [int(f) for f in keyframes],
        "solver": {"weights": editor.weights, "keyframe_method": editor.keyframe_method,
                   "keyframe_init": editor.keyframe_init, "chunk_frames": editor.chunk_frames,
                   "backend": editor.backend,
                   "iterations": editor.iterations, "refine_iterations": editor.refine_iterations,
                   "outside": editor.outside, "propagation": editor.propagation,
                   "handle_paths": getattr(editor, "handle_paths", "curve"),
                   "paths_fallback": getattr(editor, "paths_fallback", None),
                   "refine_target": getattr(editor, "refine_target", 0.0),
                   "refined_frames": int(np.count_nonzero(editor.refined)) if getattr(editor, "refined", None) is not None else 0,
                   "volume": getattr(editor, "volume", "none")},
        "counts": {"frames_solved": int(n_solved), "frames_reached": int(np.count_nonzero(reached)),
                   "frames_copied": int(T - np.count_nonzero(reached)), "keyframes": len(keyframes),
                   "constrained_vertices": int(con.size),
                   "factorizations": int(sys_.n_factorizations) if sys_ is not None else 0},
        "diagonal": diag,
        "constraint_error": {"per_frame": [float(x) for x in err], "max": float(err.max()) if T else 0.0,
                             "keyframe_targets": kerr},
        "full": bool(full),
        "distortion": {"per_frame": [float(x) for x in dist], "max": float(dist.max()) if T else 0.0,
                       "mean": float(dist.mean()) if T else 0.0},
        "smoothness": {"input_per_frame": _nan_to_none(s_in), "output_per_frame": _nan_to_none(s_out),
                       "input_mean": None if T < 3 or not full else float(np.nanmean(s_in)),
                       "output_mean": None if T < 3 or not full else float(np.nanmean(s_out)), "ratio": ratio},
        "keyframe_starts": dict(getattr(editor, "keyframe_starts", {}) or {}),
        "timings": {k: float(v) for k, v in timings.items()},
        **({"quality": qsec} if qsec is not None else {}),
    }


def write_report(report: dict, path) -> None:
    """Write a report as strict JSON (non-finite values as ``null``), atomically."""
    write_json(report, path, indent=1)
