"""Weights that carry keyframe values to every frame (paper §3, step 3).

Every propagated quantity (per-vertex rotation logarithms, handle rotations) is
a *linear* combination of its keyframe values, so one coefficient matrix
``C (T, K)`` serves them all: ``x(t) = C[t] @ x_keys``.  The rules (also in
``docs/edit-spec.md``):

- between two keys: a cubic Hermite spline, Catmull-Rom tangents on the
  uneven key times, zero tangents at the first and last key;
- an ``influence = [a, b]`` of a keyframe adds an identity key at ``a - 1``
  (``b + 1``) when no other keyframe lies between it and the keyframe, so the
  edit fades to nothing at the interval's ends and never reaches beyond them;
- before the first / after the last key, ``outside``: ``"hold"`` keeps the
  nearest key's value; ``"linear"`` fades it linearly to identity at the first
  (last) frame of the sequence; ``"none"`` is identity (the original).

Examples
--------
>>> C, reached = key_weights(5, [(2, None)], "linear")
>>> C[:, 0].tolist()
[0.0, 0.5, 1.0, 0.5, 0.0]
>>> reached.tolist()
[False, True, True, True, False]
"""

from __future__ import annotations

import numpy as np

from ..rotations.quaternion import hermite_coefficients

__all__ = ["key_weights", "KEY_WEIGHT_ZERO"]

#: a coefficient below this counts as "this frame is not reached"
KEY_WEIGHT_ZERO = 1e-12


def key_weights(n_frames: int, keyframes, outside: str = "hold") -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of each explicit keyframe at every frame.

    Parameters
    ----------
    n_frames : int
    keyframes : list of (frame, influence or None)
        ``influence`` is ``(first, last)`` inclusive.
    outside : {"hold", "linear", "none"}

    Returns
    -------
    C : (T, K) float64
        Column ``k`` for the ``k``-th keyframe in ascending frame order.
    reached : (T,) bool
        Frames where some keyframe has a non-zero coefficient (elsewhere the edit is the identity).
    """
    T = int(n_frames)
    kfs = sorted((int(f), infl) for f, infl in keyframes)
    K = len(kfs)
    if K == 0:
        return np.zeros((T, 0)), np.zeros(T, bool)
    frames = [f for f, _ in kfs]
    keys = [(f, j) for j, f in enumerate(frames)]  # (time, column or -1 for identity)
    for j, (f, infl) in enumerate(kfs):
        if infl is None:
            continue
        a, b = int(infl[0]), int(infl[1])
        prev = frames[j - 1] if j > 0 else -1
        nxt = frames[j + 1] if j + 1 < K else T
        if a > 0 and a - 1 > prev:
            keys.append((a - 1, -1))
        if b < T - 1 and b + 1 < nxt:
            keys.append((b + 1, -1))
    # identity keys from two keyframes may coincide
    keys = sorted(set(keys))
    times = np.array([t for t, _ in keys], dtype=np.float64)
    cols = [c for _, c in keys]
    t = np.arange(T, dtype=np.float64)
    Cfull = hermite_coefficients(times, t, end_tangents="zero")
    before = t < times[0]
    after = t > times[-1]
    if outside == "none":
        Cfull[before | after] = 0.0
    elif outside == "linear":
        if times[0] > 0:
            Cfull[before, 0] = t[before] / times[0]
        if times[-1] < T - 1:
            Cfull[after, -1] = (T - 1 - t[after]) / (T - 1 - times[-1])
    elif outside != "hold":
        raise ValueError(f"outside: expected 'hold', 'linear' or 'none', got {outside!r}")
    C = np.zeros((T, K))
    for c, col in enumerate(cols):
        if col >= 0:
            C[:, col] = Cfull[:, c]
    C[np.abs(C) < KEY_WEIGHT_ZERO] = 0.0
    reached = np.any(C != 0.0, axis=1)
    return C, reached
