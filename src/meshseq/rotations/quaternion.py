"""Unit quaternions in ``wxyz`` order: conversion, logarithm, sign continuity, Hermite interpolation.

The spacetime editor interpolates per-vertex rotations through the logarithms
of their unit quaternions (paper §3, step 3).  A unit quaternion
``q = (cos(a/2), sin(a/2) * axis)`` has the logarithm ``(a/2) * axis`` (a
3-vector); ``q`` and ``-q`` are the same rotation, so a sequence of keys is
first made *sign continuous* (each key in the hemisphere of the previous one)
so that interpolation never takes the long way round.

Examples
--------
>>> import numpy as np
>>> R = quat_wxyz_to_matrix(quat_exp(np.array([0.0, 0.0, np.pi / 4])))   # 90 degrees about z
>>> np.allclose(R @ [1.0, 0, 0], [0, 1, 0])
True
>>> np.allclose(quat_log(matrix_to_quat_wxyz(R)), [0, 0, np.pi / 4])
True
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "matrix_to_quat_wxyz",
    "quat_wxyz_to_matrix",
    "quat_log",
    "quat_exp",
    "quat_multiply",
    "make_sign_continuous",
    "hermite_coefficients",
    "hermite_interpolate",
    "log_to_matrix",
    "matrix_to_log",
]

_SMALL = 1e-12


def matrix_to_quat_wxyz(R) -> np.ndarray:
    """Unit quaternions of rotation matrices, ``w >= 0``.

    Parameters
    ----------
    R : (..., 3, 3) float64
        Proper rotations.

    Returns
    -------
    q_wxyz : (..., 4) float64
        Unit quaternions with non-negative ``w`` (Shepperd's method, stable for every angle).
    """
    R = np.asarray(R, dtype=np.float64)
    shape = R.shape[:-2]
    M = R.reshape(-1, 3, 3)
    m00, m11, m22 = M[:, 0, 0], M[:, 1, 1], M[:, 2, 2]
    tr = m00 + m11 + m22
    # four candidate squared components; pick the largest per matrix for stability
    cand = np.stack([1.0 + tr, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((M.shape[0], 4))
    s = np.sqrt(np.maximum(cand[np.arange(M.shape[0]), k], _SMALL)) * 2.0  # s = 4 * |component|
    a = k == 0
    q[a, 0] = 0.25 * s[a]
    q[a, 1] = (M[a, 2, 1] - M[a, 1, 2]) / s[a]
    q[a, 2] = (M[a, 0, 2] - M[a, 2, 0]) / s[a]
    q[a, 3] = (M[a, 1, 0] - M[a, 0, 1]) / s[a]
    a = k == 1
    q[a, 0] = (M[a, 2, 1] - M[a, 1, 2]) / s[a]
    q[a, 1] = 0.25 * s[a]
    q[a, 2] = (M[a, 0, 1] + M[a, 1, 0]) / s[a]
    q[a, 3] = (M[a, 0, 2] + M[a, 2, 0]) / s[a]
    a = k == 2
    q[a, 0] = (M[a, 0, 2] - M[a, 2, 0]) / s[a]
    q[a, 1] = (M[a, 0, 1] + M[a, 1, 0]) / s[a]
    q[a, 2] = 0.25 * s[a]
    q[a, 3] = (M[a, 1, 2] + M[a, 2, 1]) / s[a]
    a = k == 3
    q[a, 0] = (M[a, 1, 0] - M[a, 0, 1]) / s[a]
    q[a, 1] = (M[a, 0, 2] + M[a, 2, 0]) / s[a]
    q[a, 2] = (M[a, 1, 2] + M[a, 2, 1]) / s[a]
    q[a, 3] = 0.25 * s[a]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(shape + (4,))


def quat_wxyz_to_matrix(q_wxyz) -> np.ndarray:
    """Rotation matrices of quaternions (normalized first).

    Parameters
    ----------
    q_wxyz : (..., 4) float64

    Returns
    -------
    R : (..., 3, 3) float64
    """
    q = np.asarray(q_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_multiply(a_wxyz, b_wxyz) -> np.ndarray:
    """Hamilton product ``a * b`` of ``(..., 4)`` quaternions (the rotation ``b`` then ``a``)."""
    a = np.asarray(a_wxyz, dtype=np.float64)
    b = np.asarray(b_wxyz, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_log(q_wxyz) -> np.ndarray:
    """Logarithm of unit quaternions: ``(half angle) * axis``.

    Parameters
    ----------
    q_wxyz : (..., 4) float64
        Unit quaternions, either hemisphere (``w < 0`` gives a half angle above ``pi/2``).

    Returns
    -------
    log : (..., 3) float64
        Norm in ``[0, pi]``.  ``-1`` (a full turn) maps to ``pi`` times the x axis.
    """
    q = np.asarray(q_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w = q[..., 0]
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    half = np.arctan2(s, w)
    # half/s -> 1/w as s -> 0 (w -> +1); for w -> -1 the axis is undefined
    scale = np.where(s > _SMALL, half / np.maximum(s, _SMALL), 1.0)
    out = v * scale[..., None]
    full_turn = (s <= _SMALL) & (w < 0)
    if np.any(full_turn):
        out[full_turn] = [np.pi, 0.0, 0.0]
    return out


def quat_exp(log) -> np.ndarray:
    """Inverse of :func:`quat_log`: ``(cos|l|, sin|l| * l/|l|)``, ``(..., 3) -> (..., 4)``."""
    l = np.asarray(log, dtype=np.float64)
    a = np.linalg.norm(l, axis=-1)
    sinc = np.where(a > _SMALL, np.sin(a) / np.maximum(a, _SMALL), 1.0 - a * a / 6.0)
    return np.concatenate([np.cos(a)[..., None], l * sinc[..., None]], axis=-1)


def matrix_to_log(R) -> np.ndarray:
    """``quat_log(matrix_to_quat_wxyz(R))``: ``(..., 3, 3) -> (..., 3)``, norm in ``[0, pi/2]``."""
    return quat_log(matrix_to_quat_wxyz(R))


def log_to_matrix(log) -> np.ndarray:
    """``quat_wxyz_to_matrix(quat_exp(log))``: ``(..., 3) -> (..., 3, 3)``.

    Computed directly (Rodrigues with angle ``2 |log|``), without building quaternions.
    """
    return quat_wxyz_to_matrix(quat_exp(log))


def make_sign_continuous(q_wxyz, axis: int = 0) -> np.ndarray:
    """Flip quaternions along ``axis`` so that each lies in the hemisphere of the previous one.

    Parameters
    ----------
    q_wxyz : (..., K, ..., 4) float64
        Keys along ``axis`` (for instance ``(K, n, 4)``: ``K`` keys of ``n`` vertices).
    axis : int
        The key axis.

    Returns
    -------
    q_wxyz : same shape
        ``q[k] * sign`` with ``dot(q[k], q[k-1]) >= 0`` for every ``k``; the first key is unchanged.
    """
    q = np.moveaxis(np.array(q_wxyz, dtype=np.float64), axis, 0)
    for k in range(1, q.shape[0]):
        d = np.sum(q[k] * q[k - 1], axis=-1)
        q[k][d < 0] *= -1.0
    return np.moveaxis(q, 0, axis)


def hermite_coefficients(key_times, times, end_tangents: str = "zero") -> np.ndarray:
    """Weights of a cubic Hermite spline through keys, as a matrix (the spline is linear in its keys).

    Tangents are Catmull-Rom on a non-uniform grid,
    ``m_k = (x_{k+1} - x_{k-1}) / (t_{k+1} - t_{k-1})``; at the first and last key
    they are zero (``end_tangents="zero"``, a smooth start and stop) or one-sided
    differences (``"one_sided"``).  Outside ``[t_0, t_{K-1}]`` the row holds the nearest
    key (callers handle outside frames themselves).

    Parameters
    ----------
    key_times : (K,) float
        Strictly increasing.
    times : (T,) float
        Where to evaluate.
    end_tangents : {"zero", "one_sided"}

    Returns
    -------
    C : (T, K) float64
        ``x(times) = C @ x_keys`` for key values of any trailing shape.

    Examples
    --------
    >>> C = hermite_coefficients([0.0, 10.0], [0.0, 5.0, 10.0])
    >>> np.allclose(C, [[1, 0], [0.5, 0.5], [0, 1]])
    True
    """
    tk = np.asarray(key_times, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    K = tk.size
    C = np.zeros((t.size, K))
    if K == 0:
        return C
    if K == 1:
        C[:, 0] = 1.0
        return C
    if np.any(np.diff(tk) <= 0):
        raise ValueError("key_times must be strictly increasing")
    # tangent matrix M: m = M @ x
    M = np.zeros((K, K))
    for k in range(1, K - 1):
        dt = tk[k + 1] - tk[k - 1]
        M[k, k + 1] = 1.0 / dt
        M[k, k - 1] = -1.0 / dt
    if end_tangents == "one_sided":
        M[0, 1], M[0, 0] = 1.0 / (tk[1] - tk[0]), -1.0 / (tk[1] - tk[0])
        M[-1, -1], M[-1, -2] = 1.0 / (tk[-1] - tk[-2]), -1.0 / (tk[-1] - tk[-2])
    elif end_tangents != "zero":
        raise ValueError(f"end_tangents: expected 'zero' or 'one_sided', got {end_tangents!r}")
    seg = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, K - 2)
    t0, t1 = tk[seg], tk[seg + 1]
    h = t1 - t0
    s = np.clip((t - t0) / h, 0.0, 1.0)
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    rows = np.arange(t.size)
    C[rows, seg] += h00
    C[rows, seg + 1] += h01
    C += (h10 * h)[:, None] * M[seg] + (h11 * h)[:, None] * M[seg + 1]
    return C


def hermite_interpolate(key_times, keys, times, end_tangents: str = "zero") -> np.ndarray:
    """Evaluate the Hermite spline of :func:`hermite_coefficients` for keys ``(K, ...)`` -> ``(T, ...)``."""
    keys = np.asarray(keys, dtype=np.float64)
    C = hermite_coefficients(key_times, times, end_tangents)
    return (C @ keys.reshape(keys.shape[0], -1)).reshape((C.shape[0],) + keys.shape[1:])
