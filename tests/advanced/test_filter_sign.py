"""The cartoon filter exaggerates (X - s X*LoG, paper §4.4); a reversed sign would smooth instead."""

import numpy as np
import pytest

from meshseq.advanced.signal import cartoon_filter, gaussian_smooth


def test_cartoon_filter_amplifies_a_sine_by_the_continuous_log_gain():
    t = np.arange(200.0)
    w = 2 * np.pi / 20
    X = np.sin(w * t)[:, None]
    sigma, s = 3.0, 1.0
    Y = cartoon_filter(X, sigma, s)
    gain = np.abs(Y[40:160]).max() / np.abs(X[40:160]).max()
    # continuous: LoG_σ * sin(ωt) = -ω² e^{-σ²ω²/2} sin(ωt), so X - s X*LoG = (1 + s ω² e^{-σ²ω²/2}) X
    expected = 1 + s * w * w * np.exp(-sigma * sigma * w * w / 2)
    assert gain > 1.02
    assert abs(gain - expected) < 0.3 * (expected - 1)
    assert np.abs(gaussian_smooth(X, sigma)[40:160]).max() < 1.0  # the smoothing peer does the opposite


@pytest.mark.slow
def test_advanced_modes_pass_keyframe_init_to_the_editor():
    from meshseq.advanced._solve import solve_targets
    from meshseq.datasets import twist_bar

    seq = twist_bar(frames=5)
    h = {"top": seq.groups["top"], "bottom": seq.groups["bottom"]}
    top = seq.vertices[2, h["top"]].mean(0) + [0.0, 0.0, 0.2]
    targets = {2: {"top": (top, None)}}
    _, rep = solve_targets(seq, h, targets, {"keyframe_init": "linear"})
    assert rep["keyframe_starts"] == {"2": "linear"}
    _, rep = solve_targets(seq, h, targets, {"keyframe_init": "subspace"})
    assert rep["keyframe_starts"]["2"].startswith(("subspace", "linear (fallback"))
    assert rep["keyframe_starts"]["2"] != "linear"
