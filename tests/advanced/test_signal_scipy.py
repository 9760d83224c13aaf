"""The §4.4 filters run on scipy.ndimage; they equal the reflect-padded tap loop they replaced (issue #10)."""

import numpy as np
import pytest

from meshseq.modes.signal import cartoon_filter, convolve_reflect, gaussian_kernel, gaussian_smooth, log_kernel


def _loop_convolve(X, kernel):
    """The former hand-written convolution: mirror padding about the end samples, one shifted add per tap."""
    X = np.asarray(X, float)
    T, r = len(X), (len(kernel) - 1) // 2
    period = max(2 * (T - 1), 1)
    m = np.mod(np.arange(-r, T + r), period)
    m = np.where(m >= T, period - m, m) if T > 1 else np.zeros_like(m)
    P = X[m]
    out = np.zeros_like(X)
    for j, w in enumerate(kernel):
        out += w * P[j:j + T]
    return out


@pytest.mark.parametrize("T", [1, 2, 5, 13, 120])
@pytest.mark.parametrize("sigma", [0.5, 1.3, 3.0, 20.0])  # 20: the kernel is longer than every signal here
def test_scipy_filters_equal_the_tap_loop(T, sigma):
    rng = np.random.default_rng(T)
    X = rng.normal(size=(T, 3)) * 10 + np.linspace(0, 50, T)[:, None]
    scale = max(1.0, float(np.abs(X).max()))
    ref_log = X - 1.3 * _loop_convolve(X, log_kernel(sigma))
    ref_g = (1 - 0.7) * X + 0.7 * _loop_convolve(X, gaussian_kernel(sigma))
    assert np.abs(cartoon_filter(X, sigma, 1.3) - ref_log).max() / scale < 1e-14
    assert np.abs(gaussian_smooth(X, sigma, 0.7) - ref_g).max() / scale < 1e-14
    assert np.abs(convolve_reflect(X[:, 0], log_kernel(sigma)) - _loop_convolve(X[:, :1], log_kernel(sigma))[:, 0]).max() < 1e-12


def test_gaussian_radius_is_ceil_of_four_sigma():
    """scipy's default radius rounds 4σ; the filter keeps ceil(4σ) taps (σ = 1.3: 6, not 5)."""
    X = np.zeros((41, 1))
    X[20] = 1.0
    out = gaussian_smooth(X, 1.3)
    assert np.count_nonzero(out[:, 0]) == 2 * 6 + 1
