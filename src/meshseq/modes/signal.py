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
from .transforms import mean_rotation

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
    """Filter a rotation track ``R`` (T, 3, 3) by filtering the logs about its mean rotation.

    ``filt`` maps a ``(T, 3)`` signal to a filtered one.  Working about the
    chordal mean keeps the logs small and continuous.
    """

    R = np.asarray(R, float)
    M = mean_rotation(R)
    rel = np.einsum("ji,tjk->tik", M, R)
    L = matrix_to_log(rel)
    Lf = filt(L)
    return np.einsum("ij,tjk->tik", M, log_to_matrix(Lf))
