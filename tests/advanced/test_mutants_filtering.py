"""The filtering mode end to end (paper §4.4) against the continuous gain of its filter.

A bar oscillates (a sideways sine translation; a twist of its top that goes back and forth).  The cartoon
filter ``X - s X*LoG_sigma`` multiplies a sine of angular frequency w by ``1 + s w^2 exp(-sigma^2 w^2 / 2)``
(the LoG of a sine, written out here), the Gaussian by ``exp(-sigma^2 w^2 / 2)``; the mode filters the
root's trajectory and each handle's relative one, then solves every frame, so the output's motion must
carry that gain.  A filter of the wrong sign (smoothing instead of exaggerating), a dropped root or
relative trajectory, or a hierarchy composed the wrong way round all change the measured gain.
"""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.modes.filtering import filter_sequence
from meshseq.sequence import MeshSequence

T = 80
W = 2 * np.pi / 20  # period 20 frames
SIGMA = 3.0
#: measured gain vs the continuous one, interior frames (measured 1e-4 for the translation)
GAIN_RTOL = 0.02
INTERIOR = slice(20, 60)


def cartoon_gain(s):
    return 1 + s * W * W * np.exp(-SIGMA**2 * W * W / 2)


def gaussian_gain():
    return np.exp(-SIGMA**2 * W * W / 2)


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=2, angle=0.0, cross_divisions=3, length_divisions=6)


def handles(b):
    return {"bottom": b.groups["bottom"], "top": b.groups["top"]}


def turn_y(P, deg):
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    x, z = P[..., 0], P[..., 2]
    return np.stack([c * x + s * z, P[..., 1], -s * x + c * z], axis=-1)


def y_angle(P, Q):
    """Angle (degrees) about y of the rigid fit (SVD) of ``P`` to ``Q``."""
    P, Q = P - P.mean(0), Q - Q.mean(0)
    U, _, Vt = np.linalg.svd(Q.T @ P)
    R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    return np.degrees(np.arctan2(R[0, 2] - R[2, 0], R[0, 0] + R[2, 2]))


@pytest.mark.parametrize("kind,strength", [("cartoon", 1.0), ("cartoon", 2.0), ("gaussian", 1.0)])
def test_a_swaying_bar_sways_by_the_filter_gain(bar, kind, strength):
    t = np.arange(T)
    Vs = bar.vertices[:1] + (0.3 * np.sin(W * t))[:, None, None] * np.array([1.0, 0.0, 0.0])
    seq = MeshSequence(Vs, bar.faces, groups=bar.groups)
    out, rep = filter_sequence(seq, handles(bar), kind=kind, sigma=SIGMA, strength=strength)
    x_in = Vs.mean(1)[INTERIOR, 0]
    x_out = out.vertices.mean(1)[INTERIOR, 0]
    gain = np.abs(x_out).max() / np.abs(x_in).max()
    want = cartoon_gain(strength) if kind == "cartoon" else gaussian_gain()
    assert abs(gain - want) <= GAIN_RTOL * abs(want - 1), (gain, want)
    # the motion stays a rigid translation (every handle moves with the root)
    rel_in = Vs - Vs.mean(1, keepdims=True)
    rel_out = out.vertices - out.vertices.mean(1, keepdims=True)
    assert np.abs(rel_out - rel_in).max() <= 1e-6


@pytest.mark.parametrize("filter_root", [True, False])
def test_a_twisting_top_twists_by_the_cartoon_gain(bar, filter_root):
    # the top turns back and forth about the bar's axis (a twist growing with height); the root (the best
    # rigid fit of all vertices) turns with it by a smaller angle.  Filtered root: the whole turn gets the
    # gain; unfiltered root: only the top's turn relative to the root does
    t = np.arange(T)
    V0 = bar.vertices[0]
    y = (V0[:, 1] - V0[:, 1].min()) / np.ptp(V0[:, 1])
    amp = 30.0
    Vs = np.stack([np.stack([turn_y(V0[i], a * y[i]) for i in range(len(V0))]) for a in amp * np.sin(W * t)])
    seq = MeshSequence(Vs, bar.faces, groups=bar.groups)
    h = handles(bar)
    out, _ = filter_sequence(seq, h, kind="cartoon", sigma=SIGMA, strength=1.0, filter_root=filter_root)
    top = h["top"]
    ang_in = np.array([y_angle(V0[top], Vs[k, top]) for k in range(T)])[INTERIOR]
    root_in = np.array([y_angle(V0, Vs[k]) for k in range(T)])[INTERIOR]
    ang_out = np.array([y_angle(V0[top], out.vertices[k, top]) for k in range(T)])[INTERIOR]
    assert np.abs(ang_in).max() == pytest.approx(amp, rel=1e-6)
    g = cartoon_gain(1.0)
    top_amp, root_amp = np.abs(ang_in).max(), np.abs(root_in).max()
    assert 0.2 * amp < root_amp < 0.8 * amp
    want = g * top_amp if filter_root else root_amp + g * (top_amp - root_amp)
    got = np.abs(ang_out).max()
    assert abs(got - want) <= 0.05 * (g - 1) * top_amp, (got, want)
    # in phase with the input, not reversed
    assert np.corrcoef(ang_in, ang_out)[0, 1] > 0.999


@pytest.mark.parametrize("blend", [0, 2, 4])
def test_a_planted_foot_keeps_its_pose_and_blends_back_linearly(bar, blend):
    # the bar sways, but holds still over frames 25..35 (a footprint of its bottom handle); the bottom keeps
    # the planted position there, and d = 1..blend frames from the footprint it is the blend of its original
    # motion (weight 1 - d / (blend + 1)) and its filtered one (the same run without feet)
    T2, lo, hi = 70, 25, 35
    t = np.arange(T2)
    s = np.where(t < lo, t, np.where(t <= hi, lo, t - (hi - lo)))
    Vs = bar.vertices[:1] + (0.3 * np.sin(2 * np.pi * s / 25))[:, None, None] * np.array([1.0, 0.0, 0.0])
    seq = MeshSequence(Vs, bar.faces, groups=bar.groups)
    h = handles(bar)
    out, rep = filter_sequence(seq, h, kind="cartoon", sigma=SIGMA, feet=["bottom"], blend_frames=blend)
    free, _ = filter_sequence(seq, h, kind="cartoon", sigma=SIGMA)
    assert rep["filter"]["unfiltered_footprints"] == {"bottom": 1}
    w = np.zeros(T2)
    w[lo:hi + 1] = 1.0
    for d in range(1, blend + 1):
        w[lo - d] = w[hi + d] = 1.0 - d / (blend + 1)
    bot = h["bottom"]
    planted = Vs[lo, bot].mean(0)
    original = Vs[:, bot].mean(1)
    original[lo:hi + 1] = planted
    want = w[:, None] * original + (1 - w[:, None]) * free.vertices[:, bot].mean(1)
    got = out.vertices[:, bot].mean(1)
    assert np.abs(got - want).max() <= 1e-9
    assert np.abs(free.vertices[lo:hi + 1, bot].mean(1) - planted).max() > 1e-3  # the filter would move it
