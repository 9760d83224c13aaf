"""``smooth_deviation`` (the handle paths' temporal smoothing) on windows too short for a second difference.

With one or two frames there is no term ``x_{t+1} - 2 x_t + x_{t-1}``, so the penalized least squares of the
docstring is solved by ``x = dev`` on the free frames (and 0 elsewhere), whatever the weight; a window of a
longer sequence keeps the differences that reach outside it (held at 0 there).
"""

import numpy as np
import pytest

from meshseq.spacetime.paths import smooth_deviation


@pytest.mark.parametrize("T", [1, 2])
def test_no_second_difference_no_smoothing(T):
    dev = np.arange(T * 6, dtype=float).reshape(T, 2, 3) + 1.0
    free = np.ones(T, bool)
    np.testing.assert_allclose(smooth_deviation(dev, free, 0.5), dev, atol=1e-12)
    if T == 2:
        free[0] = False
        out = smooth_deviation(dev, free, 0.5)
        np.testing.assert_array_equal(out[0], 0.0)
        np.testing.assert_allclose(out[1], dev[1], atol=1e-12)


def test_a_two_frame_window_of_a_long_sequence_feels_the_frames_outside():
    # frames 5 and 6 of 20, both free: the differences (3,4,5), (4,5,6), (5,6,7), (6,7,8) reach outside,
    # where x = 0; written out: minimize |x5 - d5|^2 + |x6 - d6|^2 + w (x5^2 + (x6 - 2 x5)^2 + (x5 - 2 x6)^2 + x6^2)
    w = 0.5
    dev = np.array([[1.0], [2.0]])
    out = smooth_deviation(dev, np.ones(2, bool), w, first=5, total=20)
    A = np.eye(2) + w * np.array([[1 + 4 + 1, -2 - 2], [-2 - 2, 1 + 4 + 1]])
    np.testing.assert_allclose(out[:, 0], np.linalg.solve(A, dev[:, 0]), atol=1e-12)
