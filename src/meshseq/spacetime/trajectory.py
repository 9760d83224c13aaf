"""Handle trajectory editing (paper §3.1, eq. 5), in the root frame that follows the whole mesh.

A handle's centroids over time form a curve ``ĉ^t``.  After the keyframes are
edited, each keyframe gives the handle a new centroid ``c^k`` and a rotation
``G^k`` (the best rigid fit of its vertices, original -> edited).  The rotations
are interpolated to every frame (through quaternion logarithms, relative to
the handle's own moving frame ``H^t``); then the curve solves, in least
squares with the keyframe centroids fixed, the rotation-invariant relations::

    c^l - c^t = G^t (ĉ^l - ĉ^t),   l in {t - 1, t + 1}

and the handle's vertices are placed rigidly: ``p^t = c^t + G^t (p̂^t - ĉ^t)``.
Everything happens in root space (each frame's best rigid fit to frame 0
removed), so an edit made at one keyframe travels with the body when it turns.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..rotations.quaternion import log_to_matrix, make_sign_continuous, matrix_to_quat_wxyz, quat_log
from .rigid import rigid_fit

__all__ = ["interpolate_relative_rotations", "edit_trajectories", "local_translation_trajectories"]


def interpolate_relative_rotations(G_keys: np.ndarray, H_keys: np.ndarray, H_all: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Interpolate rotations given at keys relative to moving frames.

    ``Q^k = H_k^T G^k H_k`` are interpolated through sign-continuous quaternion
    logarithms with the coefficients ``C``; the result is ``H_t Q^t H_t^T``.

    Parameters
    ----------
    G_keys : (K, ..., 3, 3) float64
    H_keys : (K, ..., 3, 3) float64
        The moving frames at the keys.
    H_all : (T, ..., 3, 3) float64
        The moving frames at every frame.
    C : (T, K) float64

    Returns
    -------
    G : (T, ..., 3, 3) float64
    """
    Q = np.swapaxes(H_keys, -1, -2) @ G_keys @ H_keys
    q = make_sign_continuous(matrix_to_quat_wxyz(Q), axis=0)
    logs = quat_log(q)
    K = logs.shape[0]
    lt = (C @ logs.reshape(K, -1)).reshape((C.shape[0],) + logs.shape[1:])
    Qt = log_to_matrix(lt)
    return H_all @ Qt @ np.swapaxes(H_all, -1, -2)


def _chain_solve(c_hat: np.ndarray, G: np.ndarray, fixed: np.ndarray, c_fixed: np.ndarray) -> np.ndarray:
    """Least-squares curves: ``c_hat (T, h, 3)``, rotations ``G (T, h, 3, 3)``, ``fixed (T,)`` bool with
    positions ``c_fixed (T, h, 3)`` where fixed.  Returns ``(T, h, 3)``."""
    T = c_hat.shape[0]
    out = c_fixed.copy()
    free = np.flatnonzero(~fixed)
    if free.size == 0:
        return out
    # b_t = sum_l 1/2 (G_t + G_l)(ĉ_t - ĉ_l)
    b = np.zeros_like(c_hat)
    d = c_hat[:-1] - c_hat[1:]  # ĉ_t - ĉ_{t+1}
    M = 0.5 * np.einsum("thij,thj->thi", G[:-1] + G[1:], d)
    b[:-1] += M
    b[1:] -= M
    deg = np.full(T, 2.0)
    deg[0] = deg[-1] = 1.0 if T > 1 else 0.0
    L = sp.diags([deg, -np.ones(T - 1), -np.ones(T - 1)], [0, -1, 1], shape=(T, T), format="csr")
    con = np.flatnonzero(fixed)
    Lff = L[free][:, free].tocsc()
    rhs = b[free].reshape(free.size, -1) - L[free][:, con] @ c_fixed[con].reshape(con.size, -1)
    if con.size == 0:
        raise AssertionError("a trajectory needs at least one fixed frame")
    x = spla.spsolve(Lff, rhs)
    out[free] = np.asarray(x).reshape((free.size,) + c_hat.shape[1:])
    return out


def edit_trajectories(P: np.ndarray, key_frames, P_keys: np.ndarray, C: np.ndarray, reached: np.ndarray,
                      handle_slices) -> tuple[np.ndarray, dict]:
    """New positions of handle vertices in every frame (root space).

    Parameters
    ----------
    P : (T, k, 3) float64
        Original root-space positions of the vertices of all handles, concatenated.
    key_frames : (K,) int
        Keyframe frames, ascending (the columns of ``C``).
    P_keys : (K, k, 3) float64
        Edited root-space positions at the keyframes.
    C : (T, K) float64
        Interpolation coefficients (:func:`~meshseq.spacetime.interpolation.key_weights`).
    reached : (T,) bool
        Frames some keyframe reaches; elsewhere the original is kept.
    handle_slices : list of slice
        Which rows of ``P`` belong to each handle.

    Returns
    -------
    P_new : (T, k, 3) float64
        Exactly ``P_keys`` at keyframes, ``P`` where not reached.
    info : dict
        ``rotations`` (T, h, 3, 3) and ``centroids`` (T, h, 3) of each handle.
    """
    key_frames = np.asarray(key_frames, dtype=np.int64)
    c_hat, H = handle_motion(P, handle_slices)
    G, c = handle_trajectories(c_hat, H, key_frames, P[key_frames], P_keys, C, reached, handle_slices)
    P_new = apply_trajectories(P, G, c, c_hat, handle_slices)
    P_new[~reached] = P[~reached]
    P_new[key_frames] = P_keys
    return P_new, {"rotations": G, "centroids": c}


# the three steps of edit_trajectories, for a caller that holds a range of frames at a time (spec.stream):
# only handle_trajectories needs every frame, and it works on (T, h) per-handle quantities
def handle_motion(P: np.ndarray, handle_slices, P0: np.ndarray | None = None):
    """Per frame and handle: centroid ``c_hat (T, h, 3)`` and rigid fit ``H (T, h, 3, 3)`` from frame 0's
    positions ``P0 (k, 3)`` (default ``P[0]``) to the frame's (any range of frames gives the same rows)."""
    P0 = P[0] if P0 is None else P0
    c_hat = np.stack([P[:, s].mean(axis=1) for s in handle_slices], axis=1)
    H = np.stack([rigid_fit(np.broadcast_to(P0[s], P[:, s].shape), P[:, s])[0] for s in handle_slices], axis=1)
    return c_hat, H


def handle_trajectories(c_hat, H, key_frames, P_at_keys, P_keys, C, reached, handle_slices):
    """Rotations ``G (T, h, 3, 3)`` and centroids ``c (T, h, 3)`` of every handle in every frame (eq. 5)."""
    h = len(handle_slices)
    Gk = np.empty((key_frames.size, h, 3, 3))
    ck = np.empty((key_frames.size, h, 3))
    for j, s in enumerate(handle_slices):
        Gk[:, j] = rigid_fit(P_at_keys[:, s], P_keys[:, s])[0]
        ck[:, j] = P_keys[:, s].mean(axis=1)
    G = interpolate_relative_rotations(Gk, H[key_frames], H, C)
    G[~reached] = np.eye(3)
    fixed = ~reached
    fixed[key_frames] = True
    c_fixed = c_hat.copy()
    c_fixed[key_frames] = ck
    c = _chain_solve(c_hat, G, fixed, c_fixed)
    return G, c


def apply_trajectories(P, G, c, c_hat, handle_slices) -> np.ndarray:
    """New root-space positions of the handle vertices of a range of frames: ``c + G (P - c_hat)`` per handle."""
    P_new = np.empty_like(P)
    for j, s in enumerate(handle_slices):
        P_new[:, s] = c[:, j, None, :] + np.einsum("tab,tkb->tka", G[:, j], P[:, s] - c_hat[:, j, None, :])
    return P_new


def local_translation_trajectories(P: np.ndarray, key_frames, P_keys: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Baseline of Fig. 4: each handle vertex's keyframe displacement interpolated on its own (root space)."""
    key_frames = np.asarray(key_frames, dtype=np.int64)
    D = P_keys - P[key_frames]
    K = D.shape[0]
    return P + (C @ D.reshape(K, -1)).reshape(P.shape)
