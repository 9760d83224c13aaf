"""Which frames an edit reaches (paper §3 step 3) under each ``outside`` rule, against the rule written out.

One keyframe at frame 4 of 10 frames, with no influence interval: ``hold`` keeps its weight 1 on every
frame, ``none`` only on frame 4, and ``linear`` fades to 0 at the first and the last frame (t/4 before,
(9 - t)/5 after), so frames 0 and 9 are not reached.  A keyframe that moves nothing reaches no frame.
"""

import numpy as np
import pytest

from meshseq.spacetime.propagation import reached_frames

T = 10
KEY = 4


@pytest.fixture
def key_solution():
    Vk = np.zeros((1, 5, 3))
    Uk = Vk.copy()
    Uk[0, 2, 1] = 0.5  # the keyframe moves one vertex
    return Uk, Vk


@pytest.mark.parametrize("outside,expected", [
    ("hold", np.ones(T, bool)),
    ("none", np.arange(T) == KEY),
    ("linear", (np.arange(T) > 0) & (np.arange(T) < T - 1)),
])
def test_reached_frames_follow_the_outside_rule(key_solution, outside, expected):
    Uk, Vk = key_solution
    C, reached = reached_frames(T, [(KEY, None)], outside, Uk, Vk)
    np.testing.assert_array_equal(reached, expected)
    t = np.arange(T, dtype=float)
    want = {"hold": np.ones(T), "none": (t == KEY).astype(float),
            "linear": np.where(t < KEY, t / KEY, np.where(t > KEY, (T - 1 - t) / (T - 1 - KEY), 1.0))}[outside]
    np.testing.assert_allclose(C[:, 0], want, atol=1e-12)


@pytest.mark.parametrize("outside", ["hold", "none", "linear"])
def test_a_keyframe_that_moves_nothing_reaches_no_frame(key_solution, outside):
    _, Vk = key_solution
    C, reached = reached_frames(T, [(KEY, None)], outside, Vk.copy(), Vk)
    assert not reached.any()
