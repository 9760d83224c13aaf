"""Refinement counts (spacetime/refine.py) against the rule of its docstring, written out frame by frame.

A frame with estimated distortion ``d`` above ``limit`` needs ``ceil(log(d / limit) / log(1 / RATE))``
iterations (at most ``REFINE_MAX``); every frame ``t`` among the edited ones gets at least
``k_s - RAMP |s - t|`` for every frame ``s`` that needed ``k_s``; frames not edited get none.
"""

import math

import numpy as np
import pytest

from meshseq.spacetime.refine import RAMP, RATE, REFINE_MAX, iteration_counts


def reference(d, frames, limit, T, kmax=REFINE_MAX):
    need = [0] * T
    for f, x in zip(frames, d):
        if limit > 0 and x > limit:
            need[f] = min(kmax, math.ceil(math.log(x / limit) / math.log(1 / RATE)))
    out = [0] * T
    for t in range(T):
        if t in set(frames):
            out[t] = max([need[s] - RAMP * abs(t - s) for s in range(T) if need[s] > 0] + [need[t], 0])
    return out


@pytest.mark.parametrize("seed", range(6))
def test_iteration_counts_follow_the_documented_rule(seed):
    rng = np.random.default_rng(seed)
    T = 30
    frames = np.sort(rng.choice(T, size=20, replace=False))
    d = rng.uniform(0.5, 6.0, size=frames.size)
    limit = 1.0 + seed * 0.3
    got = iteration_counts(d, frames, limit, T)
    assert got.tolist() == reference(d, frames, limit, T)
    assert got.max() <= REFINE_MAX


def test_one_bad_frame_ramps_down_on_both_sides():
    T = 15
    frames = np.arange(T)
    d = np.full(T, 0.5)
    d[7] = 1.0 / RATE**6 - 1e-9  # needs exactly 6 iterations against limit 1
    got = iteration_counts(d, frames, 1.0, T)
    assert got.tolist() == [0, 0, 0, 0, 0, 2, 4, 6, 4, 2, 0, 0, 0, 0, 0]
    # not edited frames get nothing, and no limit means no refinement
    keep = frames != 6
    assert iteration_counts(d[keep], frames[keep], 1.0, T)[6] == 0
    assert iteration_counts(d, frames, 0.0, T).sum() == 0
