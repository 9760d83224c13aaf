"""Best rigid fits (Kabsch through :func:`meshseq.rotations.fit_rotations`) and the root frame of §4.4."""

from __future__ import annotations

import numpy as np

from ..rotations import fit_rotations

__all__ = ["rigid_fit", "root_frames", "to_root", "from_root"]


def rigid_fit(P, Q, weights=None) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation with ``Q ≈ P @ R.T + t`` in the least-squares sense, batched.

    Parameters
    ----------
    P, Q : (..., k, 3) float64
        Corresponding points (rest, moved).
    weights : (k,) float64, optional

    Returns
    -------
    R : (..., 3, 3) float64
        Proper rotation.
    t : (..., 3) float64
    """
    P = np.asarray(P, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    if weights is None:
        cp = P.mean(axis=-2)
        cq = Q.mean(axis=-2)
        S = np.swapaxes(Q - cq[..., None, :], -1, -2) @ (P - cp[..., None, :])
    else:
        w = np.asarray(weights, dtype=np.float64)
        w = w / w.sum()
        cp = np.einsum("k,...ki->...i", w, P)
        cq = np.einsum("k,...ki->...i", w, Q)
        S = np.swapaxes((Q - cq[..., None, :]) * w[:, None], -1, -2) @ (P - cp[..., None, :])
    R = fit_rotations(S)
    t = cq - (R @ cp[..., None])[..., 0]
    return R, t


def root_frames(Vs, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The root frame of every frame: the best rigid fit of frame ``t`` to frame 0 (§4.4's hierarchy root).

    Parameters
    ----------
    Vs : (T, n, 3) float64
    stride : int
        Use every ``stride``-th vertex (the fit of a large mesh needs few points).

    Returns
    -------
    A : (T, 3, 3) float64
        ``Vs[t] ≈ Vs[0] @ A[t].T + b[t]``; ``A[0] = I``, ``b[0] = 0``.
    b : (T, 3) float64
    """
    sub = Vs[:, ::stride]
    A, b = rigid_fit(np.broadcast_to(sub[0], sub.shape), sub)
    A[0] = np.eye(3)
    b[0] = 0.0
    return A, b


def to_root(X, A, b) -> np.ndarray:
    """World points ``X (T, k, 3)`` into root space: ``(X - b) @ A`` per frame."""
    return (X - b[:, None, :]) @ A


def from_root(X, A, b) -> np.ndarray:
    """Root-space points ``X (T, k, 3)`` back to world: ``X @ A.T + b`` per frame."""
    return X @ np.swapaxes(A, -1, -2) + b[:, None, :]
