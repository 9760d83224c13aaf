"""Propagation (paper §3, steps 2-5) checked against static keyframe solves at the interpolated pose.

The sequence is a bar that does not move: frame 0 is an identity keyframe and the last frame turns the top
handle (a twist about the bar's axis, a bend).  On a static input every in-between frame of the edit is the
static deformation of the bar with the top at the pose the keyframe weights interpolate (smoothstep of the
frame, here), so a separate one-frame Editor solved at that pose is the answer the propagated frame must
match.  Propagating identity rotations (zeroed logs), dropping the rotation interpolation, a step instead of
the Hermite weights, or dropping the handle paths all miss it by the size of the edit.
"""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.sequence import MeshSequence
from meshseq.spacetime import Editor, HandleTarget

T = 9
#: propagated in-between vs the static solve at the interpolated pose, relative to the size of the edit there
#: (measured: twist 0.02-0.08, bend 0.05-0.25; with zeroed rotations both ~1.0)
TWIST_RTOL = 0.12
BEND_RTOL = 0.35


@pytest.fixture(scope="module")
def still_bar():
    b = twist_bar(frames=2, angle=0.0, cross_divisions=4, length_divisions=11)
    Vs = np.repeat(b.vertices[:1], T, axis=0)
    return MeshSequence(Vs, b.faces, groups=b.groups)


def handles(seq):
    return {"bottom": seq.groups["bottom"], "top": seq.groups["top"]}


def rotation(axis, deg):
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def static_solve(seq, shift, axis, deg):
    one = MeshSequence(seq.vertices[:1], seq.faces, groups=seq.groups)
    ed = Editor(one, handles(one))
    c = seq.vertices[0, seq.groups["top"]].mean(0)
    ed.set_keyframe(0, {"top": HandleTarget(position=c + shift, rotation=rotation(axis, deg))})
    return ed.propagate().sequence.vertices[0]


@pytest.mark.parametrize("kind,shift,axis,deg,rtol", [
    ("twist", np.zeros(3), 1, 60.0, TWIST_RTOL),  # the bar's axis is y
    ("bend", np.array([-0.8, -0.4, 0.0]), 2, 60.0, BEND_RTOL),
])
def test_in_between_frames_are_the_static_edit_at_the_interpolated_pose(still_bar, kind, shift, axis, deg, rtol):
    seq = still_bar
    ed = Editor(seq, handles(seq))
    c = seq.vertices[0, seq.groups["top"]].mean(0)
    ed.set_keyframe(0, {})
    ed.set_keyframe(T - 1, {"top": HandleTarget(position=c + shift, rotation=rotation(axis, deg))})
    U = ed.propagate().sequence.vertices
    V0 = seq.vertices[0]
    for t in (2, 4, 6):
        s = t / (T - 1)
        w = 3 * s**2 - 2 * s**3  # the later key's Hermite weight (zero end tangents)
        K = static_solve(seq, w * shift, axis, w * deg)
        size = np.linalg.norm(K - V0, axis=1).max()
        miss = np.linalg.norm(U[t] - K, axis=1).max()
        assert miss <= rtol * size, (kind, t, miss, size)
    # the keyframes themselves: frame 0 untouched, the last frame the full static edit
    assert np.abs(U[0] - V0).max() <= 1e-9
    K = static_solve(seq, shift, axis, deg)
    assert np.abs(U[T - 1] - K).max() <= 1e-6 * np.linalg.norm(K - V0, axis=1).max()


def ring_angle(P, Q):
    """Angle (degrees) about y of the rigid fit (SVD, written out) of the points ``P`` to ``Q``."""
    P, Q = P - P.mean(0), Q - Q.mean(0)
    Us, _, Vt = np.linalg.svd(Q.T @ P)
    R = Us @ np.diag([1, 1, np.linalg.det(Us @ Vt)]) @ Vt
    return np.degrees(np.arctan2(R[0, 2] - R[2, 0], R[0, 0] + R[2, 2]))


def test_detail_rotates_with_the_edit_between_keyframes(still_bar):
    # a cross-section of a twisted bar turns about the axis; at mid time (weight 1/2) by half its angle at
    # the keyframe, as the rotation logs are interpolated (measured within 2 %)
    seq = still_bar
    V0 = seq.vertices[0]
    ed = Editor(seq, handles(seq))
    ed.set_keyframe(0, {})
    ed.set_keyframe(T - 1, {"top": HandleTarget(position=V0[seq.groups["top"]].mean(0), rotation=rotation(1, 80.0))})
    U = ed.propagate().sequence.vertices
    levels = np.unique(np.round(V0[:, 1], 9))
    for lev in levels[[len(levels) // 4, len(levels) // 2, 3 * len(levels) // 4]]:
        ring = np.flatnonzero(np.abs(V0[:, 1] - lev) < 1e-6)
        assert ring.size >= 8
        at_key = ring_angle(V0[ring], U[T - 1, ring])
        at_mid = ring_angle(V0[ring], U[T // 2, ring])
        assert abs(at_key) > 10.0
        assert abs(at_mid - 0.5 * at_key) <= 0.1 * abs(at_key), (lev, at_key, at_mid)
