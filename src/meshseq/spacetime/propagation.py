"""The propagation steps of paper §3 as functions of arrays (the :class:`~.editor.Editor` keeps the state).

:meth:`Editor.propagate <meshseq.spacetime.editor.Editor.propagate>` reads as the paper's steps:

1. keyframe solves (:mod:`.keyframes`, cached by the Editor);
2. per-vertex rotations at keyframes relative to the original local frames and their logarithms
   (:func:`key_values`);
3. their interpolation to every frame (:func:`meshseq.spacetime.interpolation.key_weights` gives the
   coefficients; the fused kernel of :meth:`FrameSystem.solve_propagated` applies them);
4. handle paths (:func:`moved_handles`, :func:`handle_curves`: eq. 5 in the root frame; the
   rotation-following paths of :mod:`.paths`);
5. the per-frame solves, chunk by chunk (:func:`reconstruct_frames`), then refinement where the
   distortion is high (:mod:`.refine`) with the quality measured on the way (:mod:`.quality`).
"""

from __future__ import annotations

import numpy as np

from ..rotations.quaternion import make_sign_continuous, matrix_to_quat_wxyz, quat_log
from .interpolation import key_weights
from .reconstruct import batched_local_frames
from .rigid import from_root, to_root
from .trajectory import edit_trajectories, local_translation_trajectories

__all__ = ["reached_frames", "moved_handles", "key_values", "handle_curves", "reconstruct_frames", "as_run"]


def reached_frames(T: int, keys: list, outside: str, Uk: np.ndarray, Vk: np.ndarray):
    """Step 3's coefficients ``C (T, K)`` (:func:`.interpolation.key_weights` of ``keys``, ``[(frame,
    influence)]``) and the frames ``reached (T,)`` a keyframe that moves something reaches (``Uk`` its
    solutions, ``Vk`` the original keyframes): the frames only identity keyframes reach come back exactly."""
    C, reached = key_weights(T, keys, outside)
    moving = np.any(Uk != Vk, axis=(1, 2))
    return C, reached & np.any(C[:, moving] != 0.0, axis=1)


def moved_handles(con: np.ndarray, rows: dict, Uk: np.ndarray, Vk: np.ndarray):
    """The handles the keyframes ``Uk`` move away from ``Vk`` (both ``(K, n, 3)``).

    ``con`` are the constrained vertices, ``rows[name]`` a handle's rows of ``con``.  Returns
    ``(moved names, rows of con concatenated (cat), those vertices (ids), each handle's slice of them)``.
    """
    moved = [nm for nm in rows if not np.array_equal(Uk[:, con[rows[nm]]], Vk[:, con[rows[nm]]])]
    parts = [rows[nm] for nm in moved]
    cat = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    sl, s0 = [], 0
    for r in parts:
        sl.append(slice(s0, s0 + r.size))
        s0 += r.size
    return moved, cat, con[cat], sl


def key_values(Vk, Uk, Rk, faces, rings, propagation: str) -> np.ndarray:
    """``(K, 3n)`` what propagation interpolates between keyframes: local-frame displacements
    (``displacement``), or the logs of the per-vertex rotations relative to the original local frames,
    ``Q_i^k = F_i^k^T R_i^k F_i^k`` (sign-continuous over the keyframes)."""
    Frk = batched_local_frames(Vk, faces, rings)
    if propagation == "displacement":
        keyvals = np.einsum("knab,kna->knb", Frk, Uk - Vk)
    else:
        Q = np.swapaxes(Frk, -1, -2) @ Rk @ Frk
        keyvals = quat_log(make_sign_continuous(matrix_to_quat_wxyz(Q), axis=0))
    return keyvals.reshape(len(Vk), -1)


def handle_curves(Vs, kf_idx, Uk, ids, sl, C, reached, A, b, propagation: str) -> np.ndarray:
    """Eq. (5): positions ``(T, |ids|, 3)`` of the moved handles' vertices at every frame, edited in the
    root frame ``(A, b)``; exact at keyframes, the original where no keyframe reaches."""
    P = to_root(Vs[:, ids], A, b)
    Pk = to_root(Uk[:, ids], A[kf_idx], b[kf_idx])
    if propagation == "local_translation":
        Pn = local_translation_trajectories(P, kf_idx, Pk, C)
        Pn[~reached] = P[~reached]
    else:
        Pn, _ = edit_trajectories(P, kf_idx, Pk, C, reached, sl)
    W = from_root(Pn, A, b)
    W[kf_idx] = Uk[:, ids]
    W[~reached] = Vs[~reached][:, ids]
    return W


def as_run(ts: np.ndarray):
    """A slice for a run of consecutive frames (views instead of gathered copies), else the frames."""
    if ts[-1] - ts[0] + 1 == ts.size:
        return slice(int(ts[0]), int(ts[-1]) + 1)
    return ts


def reconstruct_frames(sys_, Vs, faces, todo, step, C, keyvals, Uc_all, out, propagation: str,
                       refine_iterations: int = 0, vfix=None, paths=None, on_chunk=None) -> None:
    """Step 5: every frame of ``todo`` rebuilt into ``out`` (in place), ``step`` frames per solve.

    ``displacement`` adds the interpolated local-frame displacements; otherwise eq. (1) is solved
    with the interpolated rotations (``C @ keyvals``, fused in ``sys_.solve_propagated``) and the
    constrained positions ``Uc_all``, or with the right-hand sides the rotation paths kept
    (``paths.take_rhs``); then ``refine_iterations`` ALS iterations and the volume correction
    ``vfix``.  ``on_chunk(frames)`` after each chunk (frames: a slice or an index array).
    """
    n = Vs.shape[1]
    for s in range(0, todo.size, step):
        ts = as_run(todo[s : s + step])
        if propagation == "displacement":
            vals = (C[ts] @ keyvals).reshape(-1, n, 3)
            Fr = batched_local_frames(Vs[ts], faces, sys_.rings)
            out[ts] = Vs[ts] + np.einsum("bnac,bnc->bna", Fr, vals)
        else:
            b = None if paths is None else paths.take_rhs(todo[s])  # uniform: kept by the paths' pass
            if b is not None:
                U = sys_.solve_rhs(sys_.matrices(Vs[0]), b, Uc_all[ts])
            else:
                U = sys_.solve_propagated(Vs[ts], C[ts], keyvals, Uc_all[ts])
            if refine_iterations:
                U = sys_.refine(Vs[ts], U, refine_iterations)
            if vfix is not None:
                U = vfix.apply(Vs[ts], U)[0]
            out[ts] = U
        if on_chunk is not None:
            on_chunk(ts)
