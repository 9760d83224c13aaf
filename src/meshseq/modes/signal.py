"""Temporal filters on trajectories (paper §4.4): the cartoon animation filter and Gaussian smoothing.

Signals are ``(T, d)`` arrays (one row per frame) padded by reflection at both
ends, so a constant signal passes unchanged and nothing leaks in from outside.  The
convolutions are ``scipy.ndimage.correlate1d`` / ``gaussian_filter1d`` (mode ``"mirror"``).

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

__all__ = ["gaussian_kernel", "log_kernel", "convolve_reflect", "cartoon_filter", "gaussian_smooth",
           "filter_rotations"]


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


def cartoon_filter(X, sigma: float = 3.0, strength: float = 1.0) -> np.ndarray:
    """``X − strength · X ⊗ LoG_σ`` on a ``(T, d)`` signal (σ in frames)."""
    X = np.asarray(X, float)
    if strength == 0:
        return X.copy()
    return X - strength * convolve_reflect(X, log_kernel(sigma))


def gaussian_smooth(X, sigma: float = 3.0, strength: float = 1.0) -> np.ndarray:
    """``(1 − strength) X + strength · X ⊗ G_σ`` on a ``(T, d)`` signal (``scipy.ndimage.gaussian_filter1d``,
    radius ``ceil(4σ)``, mirror padding)."""
    X = np.asarray(X, float)
    if strength == 0:
        return X.copy()
    smooth = X if len(X) == 0 else gaussian_filter1d(X, sigma, axis=0, mode="mirror", radius=_radius(sigma))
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
    >>> S = filter_rotations(R, lambda X: gaussian_smooth(X, 1.0))   # unchanged away from the ends
    >>> bool(np.allclose(S[4:-4], R[4:-4], atol=1e-9))
    True
    """
    R = np.asarray(R, float)
    T = len(R)
    out = np.empty_like(R)
    for t in range(T):
        L = matrix_to_log(np.einsum("ji,sjk->sik", R[t], R))
        out[t] = R[t] @ log_to_matrix(np.asarray(filt(L), float)[t][None])[0]
    return out
