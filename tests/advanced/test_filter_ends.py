"""The §4.4 filters at the ends of a clip: a motion at constant speed passes unchanged, first and last
frame included (point-reflection padding), against written-out sums; mirror padding (what the filter
used before) stops a moving trajectory at the ends and fails the same checks."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.datasets.twist_bar import twist_bar
from meshseq.modes.filtering import filter_sequence
from meshseq.modes.signal import cartoon_filter, filter_rotations, gaussian_kernel, gaussian_smooth, log_kernel, pad_odd
from meshseq.sequence import MeshSequence


def odd_loop(X, kernel):
    """Σ_j w_j x(t + j − r) with x(−k) = 2 x(0) − x(k) and x(T−1+k) = 2 x(T−1) − x(T−1−k), written out
    for a kernel no longer than the signal (one reflection per end)."""
    T, r = len(X), (len(kernel) - 1) // 2
    assert r < T

    def x(i):
        if i < 0:
            return 2 * X[0] - X[-i]
        if i > T - 1:
            return 2 * X[T - 1] - X[2 * (T - 1) - i]
        return X[i]

    return np.stack([sum(w * x(t + j - r) for j, w in enumerate(kernel)) for t in range(T)])


@pytest.mark.parametrize("sigma", [0.7, 2.0, 3.0])
def test_odd_padded_filters_equal_the_written_out_sums(sigma):
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 3)) + np.linspace(0, 5, 40)[:, None]
    assert np.abs(gaussian_smooth(X, sigma, 0.6, pad="odd") - (0.4 * X + 0.6 * odd_loop(X, gaussian_kernel(sigma)))).max() < 1e-12
    assert np.abs(cartoon_filter(X, sigma, 1.2, pad="odd") - (X - 1.2 * odd_loop(X, log_kernel(sigma)))).max() < 1e-12


def test_pad_odd_repeats_for_a_kernel_longer_than_the_signal():
    X = np.array([[0.0], [1.0], [3.0]])
    P = pad_odd(X, 5)[:, 0]
    assert len(P) == 13 and P[5:8].tolist() == [0.0, 1.0, 3.0]
    # a straight line extends as the same line however far it is padded
    L = np.arange(4.0)[:, None] * 2.0 + 1.0
    assert np.allclose(pad_odd(L, 9)[:, 0], 2.0 * np.arange(-9, 13) + 1.0)


@pytest.mark.parametrize("pad,passes", [("odd", True), ("mirror", False)])
def test_a_linear_trajectory_passes_both_filters_only_with_odd_padding(pad, passes):
    X = np.outer(np.arange(30.0), [0.3, -0.1, 0.05]) + [1.0, 2.0, 3.0]
    for out in (gaussian_smooth(X, 3.0, pad=pad), cartoon_filter(X, 3.0, pad=pad)):
        assert bool(np.abs(out - X).max() < 1e-12) == passes


def test_a_constant_speed_turn_passes_the_rotation_filter_at_the_ends():
    R = Rotation.from_rotvec(np.outer(np.arange(20) * np.deg2rad(12.0), [0.2, 1.0, -0.3] / np.linalg.norm([0.2, 1.0, -0.3]))).as_matrix()
    S = filter_rotations(R, lambda L: gaussian_smooth(L, 3.0, pad="odd"))
    assert np.abs(S - R).max() < 1e-9
    M = filter_rotations(R, lambda L: gaussian_smooth(L, 3.0, pad="mirror"))
    assert np.abs(M[0] - R[0]).max() > 0.05  # mirror padding holds the turn back at the first frame


@pytest.mark.parametrize("kind", ["gaussian", "cartoon"])
def test_filtering_a_bar_spinning_and_drifting_at_constant_speed_gives_it_back(kind):
    """A rigid motion at constant linear and angular speed has nothing to smooth or exaggerate: every
    frame, the first and last included, must come back (the hierarchy's root spins with the bar, so each
    handle's relative trajectory is constant and its root trajectory linear)."""
    b = twist_bar(frames=2, angle=0.0, cross_divisions=3, length_divisions=6)
    V0 = b.vertices[0]
    T = 12
    Q = Rotation.from_rotvec(np.outer(np.arange(T) * np.deg2rad(9.0), [0.0, 1.0, 0.0])).as_matrix()
    Vs = np.einsum("tij,nj->tni", Q, V0) + np.outer(np.arange(T), [0.05, 0.01, -0.03])[:, None]
    seq = MeshSequence(Vs, b.faces, groups=b.groups)
    out, _ = filter_sequence(seq, {"bottom": b.groups["bottom"], "top": b.groups["top"]}, kind=kind, sigma=2.0)
    assert np.abs(out.vertices - Vs).max() <= 1e-6 * np.ptp(V0[:, 1])


def _spread(P):
    return np.sqrt(((P - P.mean(1, keepdims=True)) ** 2).sum(-1).mean(1))


def breathing_bar(T=12):
    """The bar drifting sideways while it grows and shrinks about its centre every 4 frames (±15 %):
    a fast change of the handles' spread that a σ = 2 Gaussian would flatten."""
    b = twist_bar(frames=2, angle=0.0, cross_divisions=3, length_divisions=6)
    V0 = b.vertices[0]
    c = V0.mean(0)
    s = 1.0 + 0.15 * np.sin(2 * np.pi * np.arange(T) / 4.0)
    Vs = c + s[:, None, None] * (V0 - c) + np.outer(np.sin(np.arange(T) / 3.0), [0.3, 0.0, 0.0])[:, None]
    return MeshSequence(Vs, b.faces, groups=b.groups), b


def test_keep_spread_of_restores_each_frames_spread_and_keeps_the_rest():
    rng = np.random.default_rng(5)
    traj = {n: (rng.normal(size=(9, 3)) * (1 + i), None) for i, n in enumerate("abc")}
    filt = {n: (rng.normal(size=(9, 3)), np.eye(3)[None].repeat(9, 0)) for n in "abc"}
    from meshseq.modes.filtering.filter import keep_spread_of

    out = keep_spread_of(traj, filt)
    P0, P1, P = (np.stack([d[n][0] for n in "abc"], 1) for d in (traj, filt, out))
    assert np.allclose(_spread(P), _spread(P0), rtol=1e-12)
    assert np.allclose(P.mean(1), P1.mean(1), atol=1e-12)  # the filtered placement
    D, D1 = P - P.mean(1, keepdims=True), P1 - P1.mean(1, keepdims=True)
    assert np.allclose(np.cross(D, D1), 0.0, atol=1e-12) and (np.einsum("tki,tki->tk", D, D1) > 0).all()  # directions
    assert all(out[n][1] is filt[n][1] for n in "abc")


def test_the_gaussian_keeps_the_handles_spread_by_default_and_the_cartoon_does_not():
    """The Gaussian smooths where the handles are, not how far apart they are: its output has the
    input's spread at every frame (the handles land on their targets); switched off, the fast
    breathing is flattened. The cartoon keeps exaggerating it by default."""
    seq, b = breathing_bar()
    h = {"bottom": b.groups["bottom"], "top": b.groups["top"]}
    want = _spread(np.stack([seq.vertices[:, ids].mean(1) for ids in h.values()], 1))

    def spread_of(out):
        return _spread(np.stack([out.vertices[:, ids].mean(1) for ids in h.values()], 1))

    out, rep = filter_sequence(seq, h, kind="gaussian", sigma=2.0)
    assert rep["filter"]["keep_spread"] is True
    assert np.abs(spread_of(out) - want).max() <= 1e-9 * want.max()
    off, _ = filter_sequence(seq, h, kind="gaussian", sigma=2.0, keep_spread=False)
    assert np.abs(spread_of(off) - want).max() > 0.05 * want.max()
    cart, rep = filter_sequence(seq, h, kind="cartoon", sigma=1.0)
    assert rep["filter"]["keep_spread"] is False and np.abs(spread_of(cart) - want).max() > 0.05 * want.max()
