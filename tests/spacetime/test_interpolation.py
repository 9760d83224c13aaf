"""Keyframe weights: Hermite between keys, influence intervals, outside modes."""

import numpy as np
import pytest

from meshseq.spacetime.interpolation import key_weights


def test_no_keyframes():
    C, reached = key_weights(5, [], "hold")
    assert C.shape == (5, 0) and not reached.any()


@pytest.mark.parametrize("outside", ["hold", "linear", "none"])
def test_keys_are_exact_at_keyframes(outside):
    C, reached = key_weights(30, [(3, None), (10, None), (25, None)], outside)
    assert np.allclose(C[[3, 10, 25]], np.eye(3))
    assert reached[3:26].all()
    inside = C[3:26]
    assert np.allclose(inside.sum(axis=1), 1.0)


def test_outside_modes():
    C, r = key_weights(10, [(4, None), (6, None)], "hold")
    assert np.allclose(C[:4, 0], 1) and np.allclose(C[7:, 1], 1) and r.all()
    C, r = key_weights(10, [(4, None), (6, None)], "none")
    assert np.allclose(C[:4], 0) and np.allclose(C[7:], 0)
    assert r.tolist() == [False] * 4 + [True] * 3 + [False] * 3
    C, r = key_weights(10, [(4, None), (6, None)], "linear")
    assert np.allclose(C[:5, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert np.allclose(C[6:, 1], [1.0, 2 / 3, 1 / 3, 0])
    assert not r[0] and not r[9]


def test_influence_interval_limits_the_reach():
    C, r = key_weights(40, [(10, (5, 15))], "hold")
    assert np.allclose(C[:5], 0) and np.allclose(C[16:], 0)
    assert C[10, 0] == 1.0 and 0 < C[7, 0] < 1 and 0 < C[14, 0] < 1
    assert r.tolist() == [False] * 5 + [True] * 11 + [False] * 24


def test_influence_does_not_cut_into_a_neighbouring_keyframe():
    # the first keyframe's interval ends after the second keyframe: the second takes over
    C, _ = key_weights(40, [(10, (0, 30)), (20, None)], "hold")
    assert np.allclose(C[20], [0, 1]) and np.allclose(C[35], [0, 1])


def test_bad_outside():
    with pytest.raises(ValueError):
        key_weights(4, [(1, None)], "wrap")
