"""Small rigid-motion helpers: up axes, Kabsch / Umeyama fits, axis-angle rotations, rotation means.

Examples
--------
>>> import numpy as np
>>> P = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
>>> R = axis_angle_matrix([0, 0, 1], 90.0)
>>> s, R2, t = similarity_fit(P, 2.0 * P @ R.T + [1, 2, 3], scale=True)
>>> round(s, 9), bool(np.allclose(R2, R)), bool(np.allclose(t, [1, 2, 3]))
(2.0, True, True)
"""

from __future__ import annotations

import numpy as np

from ..core.errors import UsageError

__all__ = [
    "up_basis",
    "similarity_fit",
    "axis_angle_matrix",
    "rotation_between",
    "project_rotation",
    "mean_rotation",
]

_AXES = {"X": 0, "Y": 1, "Z": 2}


def up_basis(up: str = "+Y") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit up vector and the two ground axes for an up-axis name.

    Parameters
    ----------
    up : {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}

    Returns
    -------
    u, e1, e2 : (3,) float64
        ``u`` the up vector; ``e1``, ``e2`` the remaining world axes in order
        (``x, z`` for ``+Y``), so 2-D ground points ``(a, b)`` mean ``a e1 + b e2``.
    """
    if not isinstance(up, str) or len(up) != 2 or up[0] not in "+-" or up[1].upper() not in _AXES:
        raise UsageError(f"up: expected one of +X -X +Y -Y +Z -Z, got {up!r}")
    k = _AXES[up[1].upper()]
    u = np.zeros(3)
    u[k] = 1.0 if up[0] == "+" else -1.0
    rest = [i for i in range(3) if i != k]
    e1 = np.eye(3)[rest[0]]
    e2 = np.eye(3)[rest[1]]
    return u, e1, e2


def similarity_fit(P, Q, weights=None, scale: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Best similarity (or rigid) transform ``Q ≈ s R P + t`` in the least-squares sense (Umeyama 1991).

    Parameters
    ----------
    P, Q : (k, 3) float64
        Corresponding points.
    weights : (k,) float64, optional
    scale : bool
        Fit the scale ``s`` (else ``s = 1``, a rigid fit — Kabsch).

    Returns
    -------
    s : float
    R : (3, 3) float64
        A proper rotation (det +1).
    t : (3,) float64
    """
    P = np.asarray(P, float)
    Q = np.asarray(Q, float)
    w = np.ones(len(P)) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    mp = w @ P
    mq = w @ Q
    X = P - mp
    Y = Q - mq
    S = (Y * w[:, None]).T @ X
    U, sig, Vt = np.linalg.svd(S)
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    D = np.array([1.0, 1.0, d])
    R = (U * D) @ Vt
    if scale:
        var = float(w @ np.einsum("ij,ij->i", X, X))
        s = float((sig * D).sum() / var) if var > 0 else 1.0
    else:
        s = 1.0
    t = mq - s * R @ mp
    return s, R, t


def axis_angle_matrix(axis, degrees: float) -> np.ndarray:
    """Rotation matrix ``(3, 3)`` by ``degrees`` about ``axis`` (right-handed)."""
    a = np.asarray(axis, float)
    n = np.linalg.norm(a)
    if n == 0:
        return np.eye(3)
    a = a / n
    th = np.deg2rad(degrees)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def rotation_between(a, b) -> np.ndarray:
    """Smallest rotations taking unit vectors ``a`` onto ``b``; ``a, b`` (3,) or (k, 3) → (3,3) or (k,3,3)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    single = a.ndim == 1 and b.ndim == 1
    a, b = np.broadcast_arrays(np.atleast_2d(a), np.atleast_2d(b))
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    v = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    K = np.zeros((len(a), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(c > -1 + 1e-12, 1.0 / (1.0 + c), 0.0)
    R = np.eye(3) + K + K @ K * f[:, None, None]
    anti = c <= -1 + 1e-12
    if np.any(anti):  # half turn about any axis perpendicular to a
        for i in np.flatnonzero(anti):
            p = np.cross(a[i], np.eye(3)[np.argmin(np.abs(a[i]))])
            R[i] = axis_angle_matrix(p, 180.0)
    return R[0] if single else R


def project_rotation(M) -> np.ndarray:
    """Nearest proper rotation(s) to ``M`` (..., 3, 3) in the Frobenius sense."""
    M = np.asarray(M, float)
    U, _, Vt = np.linalg.svd(M)
    d = np.atleast_1d(np.sign(np.linalg.det(U @ Vt)))
    d[d == 0] = 1.0
    d = d.reshape(M.shape[:-2])
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def mean_rotation(R) -> np.ndarray:
    """Chordal mean of rotations ``R`` (k, 3, 3): the rotation nearest their average."""
    return project_rotation(np.asarray(R, float).mean(axis=0))
