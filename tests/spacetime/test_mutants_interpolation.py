"""Keyframe weights against a scalar cubic Hermite spline written out here, key by key.

The reference evaluates the spline of docs/edit-spec.md for given key values directly (the four Hermite basis
polynomials, Catmull-Rom tangents on the uneven key times, zero tangents at the ends, identity keys at the
ends of an influence interval, the three ``outside`` rules); ``key_weights`` builds a coefficient matrix.
A nearest-key step, a linear blend, a changed tangent or a misplaced identity key all disagree.
"""

import numpy as np
import pytest

from meshseq.spacetime.interpolation import key_weights

#: the two computations differ by round-off only
WEIGHT_ATOL = 1e-12


def reference_curve(T, keys, values, outside):
    """The interpolated value at every frame for keys ``[(frame, influence)]`` carrying ``values``."""
    kfs = sorted(zip(keys, values), key=lambda kv: kv[0][0])
    pts = [(float(f), float(v)) for (f, _), v in kfs]  # (time, value); identity keys carry 0
    frames = [f for (f, _), _ in kfs]
    for j, ((f, infl), _) in enumerate(kfs):
        if infl is None:
            continue
        lo = frames[j - 1] if j > 0 else -1
        hi = frames[j + 1] if j + 1 < len(frames) else T
        if infl[0] > 0 and infl[0] - 1 > lo:
            pts.append((float(infl[0] - 1), 0.0))
        if infl[1] < T - 1 and infl[1] + 1 < hi:
            pts.append((float(infl[1] + 1), 0.0))
    pts = sorted(set(pts))
    tk = np.array([p[0] for p in pts])
    xk = np.array([p[1] for p in pts])
    K = tk.size
    m = np.zeros(K)  # Catmull-Rom on uneven times, zero at the first and last key
    for k in range(1, K - 1):
        m[k] = (xk[k + 1] - xk[k - 1]) / (tk[k + 1] - tk[k - 1])
    out = np.zeros(T)
    for t in range(T):
        if K == 1 or t <= tk[0] or t >= tk[-1]:
            before = t <= tk[0]
            end = 0 if before else K - 1
            if t == tk[end] or outside == "hold":
                out[t] = xk[end]
            elif outside == "linear":
                out[t] = xk[0] * t / tk[0] if before else xk[-1] * (T - 1 - t) / (T - 1 - tk[-1])
            continue
        k = int(np.searchsorted(tk, t, side="right") - 1)
        h = tk[k + 1] - tk[k]
        s = (t - tk[k]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        out[t] = h00 * xk[k] + h10 * h * m[k] + h01 * xk[k + 1] + h11 * h * m[k + 1]
    return out


CASES = [
    (12, [(5, None)]),
    (20, [(3, None), (11, None)]),
    (30, [(2, None), (7, None), (19, None), (26, None)]),  # uneven gaps: the tangents matter
    (25, [(10, (6, 14))]),
    (40, [(8, (3, 12)), (20, None), (30, (26, 35))]),
    (16, [(0, None), (15, None)]),
    (18, [(4, (0, 9)), (9, None)]),  # an influence interval that reaches the neighbouring keyframe
    # the edges of the identity-key rule (the mutation run's survivors): an interval starting at frame 1,
    # ending at T - 2, ending 1 or 2 frames before the next key, starting 1 or 2 after the previous one,
    # reaching back past the previous key; first key at 1 and last at T - 2 (the linear fade's ends)
    (12, [(5, (1, 8))]),
    (16, [(8, (4, 14))]),
    (16, [(5, (2, 9)), (10, None), (14, None)]),
    (16, [(5, (2, 8)), (10, None)]),
    (20, [(5, None), (10, (6, 14))]),
    (20, [(5, None), (10, (7, 14))]),
    (20, [(5, None), (12, (3, 16))]),
    (30, [(5, None), (12, (7, 16)), (25, None)]),
    (10, [(1, None), (8, None)]),
]


@pytest.mark.parametrize("outside", ["hold", "linear", "none"])
@pytest.mark.parametrize("T,keys", CASES)
def test_key_weights_equal_the_hermite_spline_written_out(T, keys, outside):
    C, reached = key_weights(T, keys, outside)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = rng.normal(size=len(keys))
        order = np.argsort([f for f, _ in keys])
        got = C @ x[order]  # columns in ascending frame order
        want = reference_curve(T, keys, x, outside)
        assert np.abs(got - want).max() <= WEIGHT_ATOL
    # reached: where some keyframe has a non-zero coefficient
    ones = reference_curve(T, keys, np.ones(len(keys)), outside)
    assert np.array_equal(reached, np.abs(ones) > 1e-12)


def test_no_keyframes_reach_no_frame_and_a_bad_outside_is_named():
    C, reached = key_weights(7, [], "linear")
    assert C.shape == (7, 0) and reached.dtype == bool and not reached.any()
    with pytest.raises(ValueError, match="outside: expected 'hold', 'linear' or 'none', got 'wrap'"):
        key_weights(7, [(3, None)], "wrap")


def test_between_two_keys_the_weight_is_the_smoothstep_not_a_step():
    # with zero end tangents a single span is the smoothstep 3s^2 - 2s^3 of the later key
    C, _ = key_weights(11, [(0, None), (10, None)], "hold")
    s = np.arange(11) / 10.0
    assert np.abs(C[:, 1] - (3 * s**2 - 2 * s**3)).max() <= WEIGHT_ATOL
    assert np.abs(C.sum(axis=1) - 1.0).max() <= WEIGHT_ATOL


def test_outside_rules_at_the_sequence_ends():
    C, reached = key_weights(10, [(4, None)], "linear")
    assert np.abs(C[:, 0] - np.r_[np.arange(5) / 4.0, (9 - np.arange(5, 10)) / 5.0]).max() <= WEIGHT_ATOL
    assert reached.tolist() == [False] + [True] * 8 + [False]
    C, reached = key_weights(10, [(4, None)], "none")
    assert C[:, 0].tolist() == [0.0] * 4 + [1.0] + [0.0] * 5
    assert reached.sum() == 1
    C, _ = key_weights(10, [(4, None)], "hold")
    assert C[:, 0].tolist() == [1.0] * 10
