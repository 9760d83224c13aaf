"""Footprint detection (paper §4.1) against its rule worked out by hand and scipy's rigid fits.

``still_intervals``: a frame is still when the smaller of its backward and forward steps is below
``threshold * diagonal`` (strictly), runs of still frames are bridged across at most ``merge_gap``
moving frames when the bridged gap itself is small, and runs shorter than ``min_frames`` are dropped.
``handle_trajectory`` and the planted pose are compared with ``scipy.spatial.transform.Rotation``
fits of the same points.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.core.errors import UsageError
from meshseq.modes.footprints.detect import (Footprint, _planted, detect_all, detect_footprints, footprint_frames,
                                             handle_trajectory, still_intervals)
from meshseq.sequence import MeshSequence


def track(steps):
    """A trajectory along x whose frame-to-frame steps are ``steps``."""
    x = np.concatenate([[0.0], np.cumsum(steps)])
    return np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1)


def test_single_and_empty_trajectories():
    assert still_intervals(np.zeros((1, 3)), 1.0, min_frames=1) == [(0, 0)]
    assert still_intervals(np.zeros((1, 3)), 1.0, min_frames=2) == []
    assert still_intervals(np.zeros((0, 3)), 1.0, min_frames=1) == []
    assert still_intervals(np.zeros((2, 3)), 1.0, min_frames=2) == [(0, 1)]
    assert still_intervals(np.zeros((2, 3)), 1.0, min_frames=3) == []


def test_landing_and_lift_off_frames_belong_to_the_footprint():
    # still for frames 0-3 (steps 0), moving 4-7 (steps 1), still 8-11
    c = track([0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0])
    assert still_intervals(c, 10.0, 0.01, min_frames=2) == [(0, 3), (8, 11)]
    assert still_intervals(c, 10.0, 0.01, min_frames=4) == [(0, 3), (8, 11)]
    assert still_intervals(c, 10.0, 0.01, min_frames=5) == []


def test_the_threshold_is_strict_and_relative_to_the_diagonal():
    c = track([0.125] * 5)  # exact in binary, as are 8 * 2**-6 and 16 * 2**-6
    assert still_intervals(c, 8.0, 2.0**-6, min_frames=1) == []            # 0.125 is not < 0.125
    assert still_intervals(c, 8.0, 1.01 * 2.0**-6, min_frames=1) == [(0, 5)]
    assert still_intervals(c, 16.0, 2.0**-6, min_frames=1) == [(0, 5)]     # 0.125 < 0.25


def test_a_short_jitter_is_bridged_but_a_step_is_not():
    # still 0-3, one frame jitters by 0.5 and comes back, still again
    c = np.zeros((9, 3))
    c[4, 0] = 0.5
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=1) == [(0, 8)]
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=0) == [(0, 3), (5, 8)]
    # the same gap, but the foot lands somewhere else: two footprints
    c2 = c.copy()
    c2[5:, 0] = 1.0
    assert still_intervals(c2, 10.0, 0.01, min_frames=2, merge_gap=1) == [(0, 3), (5, 8)]
    # a gap of two moving frames (steps of 0.5 in and out) needs merge_gap >= 2
    c3 = np.zeros((10, 3))
    c3[4, 0], c3[5, 0] = 0.5, -0.5
    assert still_intervals(c3, 10.0, 0.01, min_frames=2, merge_gap=1) == [(0, 3), (6, 9)]
    assert still_intervals(c3, 10.0, 0.01, min_frames=2, merge_gap=2) == [(0, 9)]


def test_the_bridge_tolerance_grows_with_the_gap():
    # two moving frames (0.5, 1.0), then the foot lands at x: bridged when x < 0.01 * 10 * 3 = 0.3
    c = np.zeros((10, 3))
    c[4, 0], c[5, 0] = 0.5, 1.0
    c[6:, 0] = 0.25
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=2) == [(0, 9)]
    c[6:, 0] = 0.35
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=2) == [(0, 3), (6, 9)]
    # one moving frame (a gap of 2 frames between the runs' ends): bridged below 0.2 only
    c = np.zeros((9, 3))
    c[4, 0] = 1.0
    c[5:, 0] = 0.15
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=1) == [(0, 8)]
    c[5:, 0] = 0.25
    assert still_intervals(c, 10.0, 0.01, min_frames=2, merge_gap=1) == [(0, 3), (5, 8)]


def _handle(rng, k=5):
    return rng.normal(size=(k, 3))


def test_handle_trajectory_matches_scipy_fits(rng):
    P = _handle(rng)
    rots = Rotation.random(6, random_state=1)
    shifts = rng.normal(size=(6, 3))
    H = np.stack([rots[t].apply(P) + shifts[t] for t in range(6)])
    Vs = np.concatenate([H, rng.normal(size=(6, 4, 3))], axis=1)
    cen, R = handle_trajectory(Vs, np.arange(5), ref=2)
    np.testing.assert_allclose(cen, H.mean(1), atol=1e-12)
    for t in range(6):
        want = (rots[t] * rots[2].inv()).as_matrix()  # from the handle at ref onto the handle at t
        np.testing.assert_allclose(R[t], want, atol=1e-9)
        assert np.linalg.det(R[t]) == pytest.approx(1.0)


def test_handle_trajectory_of_a_mirrored_handle_is_a_rotation(rng):
    P = _handle(rng, 6)
    H = np.stack([P, P * [1, 1, -1]])
    _, R = handle_trajectory(H, np.arange(6))
    assert np.linalg.det(R[1]) == pytest.approx(1.0)
    np.testing.assert_allclose(R[0], np.eye(3), atol=1e-12)


def test_handles_of_fewer_than_three_vertices_do_not_turn():
    H = np.array([[[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [0, 1, 0]]], float)
    _, R = handle_trajectory(H, [0, 1])
    np.testing.assert_array_equal(R, np.broadcast_to(np.eye(3), (2, 3, 3)))


def test_planted_pose_is_the_rigid_fit_to_the_mean_shape(rng):
    P = _handle(rng, 5)
    rot = Rotation.from_rotvec([0.2, -0.4, 0.3])
    t = np.array([1.0, 2.0, -0.5])
    noise = rng.normal(scale=0.01, size=(4, 5, 3))
    noise -= noise.mean(0)  # the mean shape is exactly the moved one
    H = rot.apply(P) + t + noise
    p, R, V = _planted(H, P)
    np.testing.assert_allclose(R, rot.as_matrix(), atol=1e-9)
    np.testing.assert_allclose(V, rot.apply(P) + t, atol=1e-9)
    np.testing.assert_allclose(p, V.mean(0), atol=1e-12)
    # two vertices: a translation of the shape onto the mean centroid
    P2 = P[:2]
    H2 = P2 + [[[0.3, 0.0, 0.0]], [[0.5, 0.0, 0.0]]]
    p, R, V = _planted(H2, P2)
    np.testing.assert_array_equal(R, np.eye(3))
    np.testing.assert_allclose(V, P2 + [0.4, 0, 0], atol=1e-12)
    # three vertices are enough to turn
    P3 = P[:3]
    p, R, V = _planted(rot.apply(P3)[None], P3)
    np.testing.assert_allclose(R, rot.as_matrix(), atol=1e-9)


def _stepping_sequence():
    """A 4-vertex foot planted at frames 0-4, moving 5-8, planted again (turned 30 degrees) at 9-14."""
    foot = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0.2, 1]], float)
    body = np.array([[0, 5, 0], [0, 5, 5], [5, 5, 0]], float)
    turn = Rotation.from_euler("y", 30, degrees=True)
    T = 15
    Vs = np.empty((T, 7, 3))
    for t in range(T):
        if t <= 4:
            f = foot
        elif t >= 9:
            f = turn.apply(foot) + [3, 0, 0]
        else:
            f = foot + [0.75 * (t - 4), 0.5, 0]
        Vs[t] = np.concatenate([f, body])
    F = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6]])
    return MeshSequence(Vs, F), foot, turn


def test_detect_footprints_on_a_step():
    seq, foot, turn = _stepping_sequence()
    fps = detect_footprints(seq, [0, 1, 2, 3], handle="foot", speed_threshold=0.001, min_frames=3)
    assert [(f.start, f.end) for f in fps] == [(0, 4), (9, 14)]
    assert all(f.handle == "foot" for f in fps)
    np.testing.assert_allclose(fps[0].vertices, foot, atol=1e-12)
    np.testing.assert_allclose(fps[0].rotation, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(fps[1].rotation, turn.as_matrix(), atol=1e-9)
    np.testing.assert_allclose(fps[1].vertices, turn.apply(foot) + [3, 0, 0], atol=1e-9)
    np.testing.assert_allclose(fps[1].position, (turn.apply(foot) + [3, 0, 0]).mean(0), atol=1e-9)
    assert fps[1].n_frames == 6 and list(fps[1].frames) == list(range(9, 15))
    d = fps[1].to_dict()
    assert d["handle"] == "foot" and (d["start"], d["end"], d["frames"]) == (9, 14, 6)
    np.testing.assert_allclose(d["position"], fps[1].position)
    np.testing.assert_allclose(d["rotation"], fps[1].rotation)
    both = detect_all(seq, {"foot": [0, 1, 2, 3], "body": [4, 5, 6]}, min_frames=3)
    assert [(f.start, f.end) for f in both["body"]] == [(0, 14)]
    assert both["foot"][0].handle == "foot" and both["body"][0].handle == "body"
    assert footprint_frames({"foot": fps}) == list(range(0, 5)) + list(range(9, 15))
    assert footprint_frames(both) == list(range(15))


@pytest.mark.parametrize("ids,msg", [
    ([], "handle 'foot': expected a non-empty list of vertex indices"),
    ([[0, 1]], "handle 'foot': expected a non-empty list of vertex indices"),
    ([0, 7], "handle 'foot': vertex index out of range for 7 vertices"),
    ([-1, 2], "handle 'foot': vertex index out of range for 7 vertices"),
])
def test_bad_handles_are_named(ids, msg):
    seq, _, _ = _stepping_sequence()
    with pytest.raises(UsageError) as e:
        detect_footprints(seq, ids, handle="foot")
    assert str(e.value) == msg or str(e.value).startswith(msg)


def test_footprint_dataclass():
    fp = Footprint("h", 3, 5, np.zeros(3), np.eye(3))
    assert fp.n_frames == 3 and list(fp.frames) == [3, 4, 5] and fp.vertices is None
