"""Temporal filters on trajectories (paper §4.4): the cartoon animation filter and Gaussian smoothing.

Signals are ``(T, d)`` arrays (one row per frame) padded at both ends, so nothing leaks in from
outside.  Two paddings (``pad``):

- ``"odd"`` (what the §4.4 filter uses): point reflection about the end samples, ``x(−k) = 2 x(0) − x(k)``,
  so a constant *and a linear* signal pass unchanged: a trajectory still moving at the first or last
  frame keeps its speed there.  Mirror padding (``x(−k) = x(k)``) stops it instead: on the elastic
  cow the Gaussian (σ = 3) moved the head's frame-0 target 0.14 (2 % of the diagonal) and spread the
  handles 13 % at frame 0 although the motion there is smooth.
- ``"mirror"``: ``x(−k) = x(k)`` (``scipy.ndimage`` mode ``"mirror"``): a constant passes unchanged.

The convolutions are ``scipy.ndimage.correlate1d`` / ``gaussian_filter1d``.

- :func:`cartoon_filter`: ``X* = X − strength · (X ⊗ LoG_σ)`` (Wang et al. 2006),
  which anticipates and overshoots motion; ``strength = 0`` returns ``X``.
- :func:`gaussian_smooth`: ``X* = (1 − strength) X + strength · (X ⊗ G_σ)``.

Examples
--------
>>> import numpy as np
>>> X = np.ones((10, 3))
>>> bool(np.allclose(cartoon_filter(X, sigma=2.0), X)), bool(np.allclose(gaussian_smooth(X, 2.0), X))
(True, True)
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import correlate1d, gaussian_filter1d

from ..core.errors import UsageError
from ..rotations.quaternion import log_to_matrix, matrix_to_log

__all__ = ["gaussian_kernel", "log_kernel", "convolve_reflect", "pad_odd", "cartoon_filter", "gaussian_smooth",
           "filter_rotations", "PADS"]

#: the end paddings of :func:`cartoon_filter` and :func:`gaussian_smooth`
PADS = ("mirror", "odd")


def _radius(sigma: float) -> int:
    if not np.isfinite(sigma) or sigma <= 0:
        raise UsageError(f"sigma: expected a positive number of frames, got {sigma!r}")
    return max(1, int(np.ceil(4.0 * sigma)))


def gaussian_kernel(sigma: float) -> np.ndarray:
    """Normalized Gaussian taps ``(2r+1,)``, ``r = ceil(4σ)``."""
    r = _radius(sigma)
    t = np.arange(-r, r + 1, dtype=float)
    g = np.exp(-0.5 * (t / sigma) ** 2)
    return g / g.sum()


def log_kernel(sigma: float) -> np.ndarray:
    """Laplacian-of-Gaussian taps ``g''(t)`` with zero sum (a constant signal gives zero)."""
    g = gaussian_kernel(sigma)
    r = (len(g) - 1) // 2
    t = np.arange(-r, r + 1, dtype=float)
    k = (t * t / sigma**4 - 1.0 / sigma**2) * g
    return k - g * k.sum()  # exact zero sum, still symmetric


def convolve_reflect(X, kernel) -> np.ndarray:
    """Convolve each column of ``X`` (T, d) with a symmetric ``kernel``, reflect-padded about the end
    samples (…, x2, x1, x0, x1, x2, …: ``scipy.ndimage`` mode ``"mirror"``, repeated for long kernels)."""
    X = np.asarray(X, float)
    if len(X) == 0:
        return X
    return correlate1d(X, np.asarray(kernel, float), axis=0, mode="mirror")


def pad_odd(X, r: int) -> np.ndarray:
    """``X`` (T, d) extended by ``r`` rows at each end by point reflection about the end samples
    (``x(−k) = 2 x(0) − x(k)``, ``x(T−1+k) = 2 x(T−1) − x(T−1−k)``), repeated for ``r ≥ T``; ``(T + 2r, d)``.

    >>> pad_odd(np.array([[0.0], [1.0], [3.0]]), 2)[:, 0].tolist()
    [-3.0, -1.0, 0.0, 1.0, 3.0, 5.0, 6.0]
    """
    X = np.asarray(X, float)
    if len(X) < 2:
        return np.repeat(X, 2 * r + 1, axis=0) if len(X) else X
    P, left, right = X, 0, 0
    while left < r or right < r:
        m = min(r - left, len(P) - 1)
        if m > 0:
            P = np.concatenate([2 * P[0] - P[1:m + 1][::-1], P])
            left += m
        m = min(r - right, len(P) - 1)
        if m > 0:
            P = np.concatenate([P, 2 * P[-1] - P[-m - 1:-1][::-1]])
            right += m
    return P


def _check_pad(pad):
    if pad not in PADS:
        raise UsageError(f"pad: expected one of {', '.join(map(repr, PADS))}, got {pad!r}")


def cartoon_filter(X, sigma: float = 3.0, strength: float = 1.0, pad: str = "mirror") -> np.ndarray:
    """``X − strength · X ⊗ LoG_σ`` on a ``(T, d)`` signal (σ in frames; ``pad``: see the module docstring)."""
    X = np.asarray(X, float)
    _check_pad(pad)
    if strength == 0:
        return X.copy()
    k = log_kernel(sigma)
    if pad == "odd" and len(X):
        r = (len(k) - 1) // 2
        return X - strength * correlate1d(pad_odd(X, r), k, axis=0, mode="nearest")[r:r + len(X)]
    return X - strength * convolve_reflect(X, k)


def gaussian_smooth(X, sigma: float = 3.0, strength: float = 1.0, pad: str = "mirror") -> np.ndarray:
    """``(1 − strength) X + strength · X ⊗ G_σ`` on a ``(T, d)`` signal (``scipy.ndimage.gaussian_filter1d``,
    radius ``ceil(4σ)``; ``pad``: see the module docstring)."""
    X = np.asarray(X, float)
    _check_pad(pad)
    if strength == 0:
        return X.copy()
    r = _radius(sigma)
    if len(X) == 0:
        smooth = X
    elif pad == "odd":
        smooth = gaussian_filter1d(pad_odd(X, r), sigma, axis=0, mode="nearest", radius=r)[r:r + len(X)]
    else:
        smooth = gaussian_filter1d(X, sigma, axis=0, mode="mirror", radius=r)
    return (1.0 - strength) * X + strength * smooth


def filter_rotations(R, filt) -> np.ndarray:
    """Filter a rotation track ``R`` (T, 3, 3): at every frame ``t`` the filter runs on the logs of the
    track relative to ``R[t]`` (``log(R[t]^T R[s])``, zero at ``t``) and ``R*[t] = R[t] exp(filtered[t])``.

    ``filt`` maps a ``(T, 3)`` signal to a filtered one.  Linearizing about each frame's own rotation
    keeps the logs small wherever the filter's window reaches (a few σ), so a track that turns by
    more than 180° overall (the elastic cow spins while it jumps) is filtered as smoothly as a
    small wobble; logs about one mean rotation wrap at 180° there and the filter then averages
    rotations half a turn apart (measured: Gaussian targets 180° off the input on the cow).

    >>> Z = lambda a: np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    >>> R = np.stack([Z(a) for a in np.linspace(0, 2 * np.pi, 17)])   # a whole turn at constant speed
    >>> S = filter_rotations(R, lambda X: gaussian_smooth(X, 1.0))   # mirror padding: unchanged away from the ends
    >>> bool(np.allclose(S[4:-4], R[4:-4], atol=1e-9)), bool(np.allclose(S, R, atol=1e-3))
    (True, False)
    >>> S = filter_rotations(R, lambda X: gaussian_smooth(X, 1.0, pad="odd"))   # odd padding: everywhere
    >>> bool(np.allclose(S, R, atol=1e-9))
    True
    """
    R = np.asarray(R, float)
    T = len(R)
    out = np.empty_like(R)
    for t in range(T):
        L = matrix_to_log(np.einsum("ji,sjk->sik", R[t], R))
        out[t] = R[t] @ log_to_matrix(np.asarray(filt(L), float)[t][None])[0]
    return out
