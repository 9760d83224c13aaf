"""Footprint editing (paper §4.1): the planted poses, their edits, the terrain placement, the body's motion
and the keyframe targets, against the rules of ``planting.py``'s docstrings worked out by hand.

Rotations are built with scipy; heights and clearances on a plane and a 45-degree slope are computed in
closed form; the time tracks (constant over a footprint, linear between footprints, held outside) are
``numpy.interp``-free here: written frame by frame.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.core.errors import SpecError
from meshseq.modes.footprints.detect import Footprint
from meshseq.modes.footprints.planting import (body_motion, body_offsets, edit_footprints, foot_skate,
                                               footprint_targets, ground_height, keyed_targets, place_on_terrain,
                                               transform_footprint)
from meshseq.modes.footprints.terrain import PlaneTerrain, SlopeTerrain
from meshseq.sequence import MeshSequence

FOOT = np.array([[0.0, 0.1, 0.0], [0.4, 0.1, 0.0], [0.0, 0.3, 0.2], [0.4, 0.2, 0.2]])


def fp(start, end, shift=(0.0, 0.0, 0.0), handle="foot", V=FOOT):
    V = V + np.asarray(shift)
    return Footprint(handle, start, end, V.mean(0), np.eye(3), V)


def test_transform_footprint_about_its_centre_or_a_point():
    f = fp(0, 3)
    R = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    g = transform_footprint(f, R=R, t=[1.0, 0, 0])
    c = FOOT.mean(0)
    np.testing.assert_allclose(g.vertices, (FOOT - c) @ R.T + c + [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g.position, c + [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g.rotation, R, atol=1e-12)
    h = transform_footprint(f, R=R, about=[0.0, 0, 0])
    np.testing.assert_allclose(h.vertices, FOOT @ R.T, atol=1e-12)
    k = transform_footprint(f)
    np.testing.assert_array_equal(k.vertices, FOOT)
    assert (g.handle, g.start, g.end) == ("foot", 0, 3)
    np.testing.assert_array_equal(f.vertices, FOOT)  # the input is not changed


def test_edit_footprints_translate_position_rotate_and_index():
    fps = {"foot": [fp(0, 2), fp(5, 7, (1.0, 0, 0))], "hand": [fp(0, 9, handle="hand")]}
    out = edit_footprints(fps, [{"handle": "foot", "translate": [0.0, 0.5, 0.0]}])
    for a, b in zip(fps["foot"], out["foot"]):
        np.testing.assert_allclose(b.vertices, a.vertices + [0, 0.5, 0], atol=1e-12)
    assert out["hand"][0] is fps["hand"][0]
    np.testing.assert_array_equal(fps["foot"][0].vertices, FOOT)  # the input lists are not changed
    out = edit_footprints(fps, [{"handle": "foot", "index": 1, "position": [3.0, 0.0, 2.0],
                                 "rotate": {"axis": [0, 1, 0], "degrees": 90}}])
    np.testing.assert_array_equal(out["foot"][0].vertices, fps["foot"][0].vertices)
    g = out["foot"][1]
    np.testing.assert_allclose(g.position, [3, 0, 2], atol=1e-12)
    R = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    V1 = fps["foot"][1].vertices
    np.testing.assert_allclose(g.vertices, (V1 - V1.mean(0)) @ R.T + [3, 0, 2], atol=1e-12)
    np.testing.assert_allclose(g.rotation, R, atol=1e-12)
    # rotate and translate: about the centre, then moved
    out = edit_footprints(fps, [{"handle": "foot", "index": 0, "translate": [0, 0, 1.0],
                                 "rotate": {"axis": [0, 1, 0], "degrees": -30}}])
    R = Rotation.from_euler("y", -30, degrees=True).as_matrix()
    np.testing.assert_allclose(out["foot"][0].vertices, (FOOT - FOOT.mean(0)) @ R.T + FOOT.mean(0) + [0, 0, 1],
                               atol=1e-12)


def test_edit_footprints_errors_name_the_key():
    fps = {"foot": [fp(0, 2)], "hand": []}
    with pytest.raises(SpecError) as e:
        edit_footprints(fps, [{"handle": "toe"}], key="footprints.edits")
    assert "unknown foot handle 'toe' (expected one of: foot, hand)" in str(e.value)
    assert e.value.key == "footprints.edits[0].handle"
    with pytest.raises(SpecError) as e:
        edit_footprints(fps, [{"handle": "foot"}, {"handle": "foot", "index": 1}], key="k")
    assert "footprint index 1 out of range: handle 'foot' has 1 footprints" in str(e.value)
    assert e.value.key == "k[1].index"


def test_ground_height_is_the_lowest_vertex_along_up():
    Vs = np.stack([FOOT, FOOT + [0, -0.5, 3.0]])
    seq = MeshSequence(Vs, [[0, 1, 2], [1, 3, 2]])
    assert ground_height(seq) == pytest.approx(-0.4)
    assert ground_height(seq, "+Z") == pytest.approx(0.0)
    assert ground_height(seq, "-Y") == pytest.approx(-0.3)


def test_place_on_a_plane_keeps_or_drops_the_clearance():
    up = np.array([0.0, 1, 0])
    fps = {"foot": [fp(0, 2)], "hand": [fp(0, 2, (0, 1.0, 0), "hand")]}
    ground = 0.0
    plane = PlaneTerrain(0.5)
    out = place_on_terrain(fps, plane, ground, mode="project")
    # lowest vertex 0.1 above the old ground: 0.1 above the new one
    assert (out["foot"][0].vertices @ up).min() == pytest.approx(0.6)
    np.testing.assert_allclose(out["foot"][0].vertices - out["foot"][0].vertices.mean(0), FOOT - FOOT.mean(0),
                               atol=1e-12)
    out = place_on_terrain(fps, plane, ground, mode="place")
    assert (out["foot"][0].vertices @ up).min() == pytest.approx(0.5)
    # a foot below the old ground has no clearance to keep
    low = {"foot": [fp(0, 2, (0, -0.3, 0))]}
    out = place_on_terrain(low, plane, ground, mode="project")
    assert (out["foot"][0].vertices @ up).min() == pytest.approx(0.5)
    out = place_on_terrain(fps, plane, ground, handles=["hand"])
    assert out["foot"][0] is fps["foot"][0]
    assert (out["hand"][0].vertices @ up).min() == pytest.approx(0.5 + 1.1)


def test_place_on_a_slope_turns_the_foot_to_the_normal():
    slope = SlopeTerrain(angle_degrees=45.0, start=-10.0)  # rising along +x everywhere near the foot
    f = fp(0, 2, (1.0, 0, 0))
    out = place_on_terrain({"foot": [f]}, slope, 0.0, mode="place", align_normal=True)
    g = out["foot"][0]
    n = np.array([-1.0, 1.0, 0]) / np.sqrt(2)
    np.testing.assert_allclose(g.rotation @ [0, 1, 0], n, atol=1e-9)
    # its lowest point (relative to the surface) touches the surface
    gap = g.vertices[:, 1] - slope.height(g.vertices)
    assert gap.min() == pytest.approx(0.0, abs=1e-12)
    flat = place_on_terrain({"foot": [f]}, slope, 0.0, mode="place", align_normal=False)["foot"][0]
    np.testing.assert_allclose(flat.rotation, np.eye(3), atol=1e-12)
    gap = flat.vertices[:, 1] - slope.height(flat.vertices)
    assert gap.min() == pytest.approx(0.0, abs=1e-12)


def written_track(T, keys_vals):
    """Held before the first key, linear between keys, held after the last: frame by frame."""
    keys = [k for k, _ in keys_vals]
    vals = [np.asarray(v, float) for _, v in keys_vals]
    out = np.empty((T, 3))
    for t in range(T):
        if t <= keys[0]:
            out[t] = vals[0]
        elif t >= keys[-1]:
            out[t] = vals[-1]
        else:
            j = max(i for i in range(len(keys)) if keys[i] <= t)
            if keys[j] == t:
                out[t] = vals[j]
            else:
                w = (t - keys[j]) / (keys[j + 1] - keys[j])
                out[t] = (1 - w) * vals[j] + w * vals[j + 1]
    return out


def test_body_offsets_are_the_mean_of_the_feet_tracks():
    T = 12
    old = {"l": [fp(1, 2), fp(6, 8)], "r": [fp(3, 4)], "none": []}
    new = {"l": [fp(1, 2, (0, 0.2, 0)), fp(6, 8, (0, 0.6, 0))], "r": [fp(3, 4, (1.0, 0, 0))], "none": []}
    D = body_offsets(old, new, T, sigma=0)
    want_l = written_track(T, [(1, [0, 0.2, 0]), (2, [0, 0.2, 0]), (6, [0, 0.6, 0]), (8, [0, 0.6, 0])])
    want_r = written_track(T, [(3, [1, 0, 0]), (4, [1, 0, 0])])
    np.testing.assert_allclose(D, (want_l + want_r) / 2, atol=1e-12)
    S = body_offsets(old, new, T, sigma=2.0)
    assert np.abs(S - D).max() > 1e-3  # smoothed
    np.testing.assert_allclose(S.mean(0), D.mean(0), atol=0.05)
    np.testing.assert_array_equal(body_offsets({"none": []}, {"none": []}, T), np.zeros((T, 3)))
    np.testing.assert_allclose(body_offsets(old, new, 2, sigma=2.0), (want_l + want_r)[:2] / 2, atol=1e-12)


def test_body_motion_with_two_feet_translates_by_the_mean_track():
    T = 10
    Vs = np.stack([np.concatenate([FOOT, FOOT + [0, 0, 1.0], [[0.2, 1.0, 0.5]]]) for _ in range(T)])
    seq = MeshSequence(Vs, [[0, 1, 2], [4, 5, 6], [2, 6, 8]])
    feet = {"l": [0, 1, 2, 3], "r": [4, 5, 6, 7]}
    old = {"l": [fp(0, 3)], "r": [fp(5, 9)]}
    new = {"l": [fp(0, 3, (0, 0.4, 0))], "r": [fp(5, 9, (0, 0.2, 0))]}
    R, t = body_motion(seq, feet, old, new, sigma=0)
    np.testing.assert_array_equal(R, np.broadcast_to(np.eye(3), (T, 3, 3)))
    np.testing.assert_allclose(t, (written_track(T, [(0, [0, .4, 0]), (3, [0, .4, 0])])
                                   + written_track(T, [(5, [0, .2, 0]), (9, [0, .2, 0])])) / 2, atol=1e-12)


def test_body_motion_with_four_feet_leans_into_a_climb():
    """Front feet raised by h over a wheelbase d: the body pitches by atan(h / d) (front up), about its centre."""
    T = 6
    d = 2.0
    foot = FOOT[:3] * 0.1
    pos = {"fl": [d / 2, 0, 0.5], "fr": [d / 2, 0, -0.5], "hl": [-d / 2, 0, 0.5], "hr": [-d / 2, 0, -0.5]}
    verts = np.concatenate([foot + p for p in pos.values()] + [[[0.0, 1.0, 0.0], [0.5, 1.0, 0.0], [0, 1.0, 0.5]]])
    seq = MeshSequence(np.repeat(verts[None], T, 0), [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [12, 13, 14]])
    feet = {n: [3 * i, 3 * i + 1, 3 * i + 2] for i, n in enumerate(pos)}
    old = {n: [Footprint(n, 0, T - 1, (foot + p).mean(0), np.eye(3), foot + p)] for n, p in pos.items()}
    h = 0.5
    new = {n: [Footprint(n, 0, T - 1, (foot + p).mean(0) + [0, h if p[0] > 0 else 0, 0], np.eye(3),
                         foot + p + [0, h if p[0] > 0 else 0, 0])] for n, p in pos.items()}
    R, t = body_motion(seq, feet, old, new, sigma=0)
    ang = np.degrees(np.arctan(h / d))
    for k in range(T):
        r = Rotation.from_matrix(R[k])
        # about the axis across the body (z here), nose (+x) up
        np.testing.assert_allclose(abs(r.as_rotvec(degrees=True)[2]), ang, atol=1e-6)
        np.testing.assert_allclose((R[k] @ [1.0, 0, 0])[1], np.sin(np.radians(ang)), atol=1e-9)
        np.testing.assert_allclose(r.as_rotvec()[:2], 0, atol=1e-9)
    # the body centre rises by the mean height change (h / 2) and stays over the feet's centre
    c = seq.vertices.mean(1)[0]
    m = np.array([0.0, 0, 0]) + np.mean([np.asarray(p) for p in pos.values()], 0) + foot.mean(0) * [1, 0, 1]
    pivot = np.array([m[0], c[1], m[2]])
    np.testing.assert_allclose(R[0] @ pivot + t[0], pivot + [0, h / 2, 0], atol=1e-9)


def test_footprint_targets_hold_the_planted_pose_and_interpolate_between():
    T = 9
    V = np.stack([np.concatenate([FOOT + [0.1 * k, 0.05 * k, 0], [[0, 2.0, 0]]]) for k in range(T)])
    seq = MeshSequence(V, [[0, 1, 2], [1, 3, 2], [2, 3, 4]])
    ids = [0, 1, 2, 3]
    R2 = Rotation.from_euler("y", 20, degrees=True).as_matrix()
    P2 = (FOOT - FOOT.mean(0)) @ R2.T + FOOT.mean(0) + [1.0, 0, 0]
    fps = {"foot": [fp(1, 2), Footprint("foot", 6, 7, P2.mean(0), R2, P2)], "other": []}
    tg = footprint_targets(seq, {"foot": ids}, fps)
    assert sorted(tg) == list(range(T))
    for k in (1, 2):
        pos, R = tg[k]["foot"]
        np.testing.assert_allclose(pos, FOOT.mean(0), atol=1e-12)
        # relative to the handle at that frame (a translation of FOOT): identity
        np.testing.assert_allclose(R, np.eye(3), atol=1e-9)
    for k in (6, 7):
        pos, R = tg[k]["foot"]
        np.testing.assert_allclose(pos, P2.mean(0), atol=1e-12)
        np.testing.assert_allclose(R, R2, atol=1e-9)
    # between: the correction (planted minus the input's centroid) is linear in time, the rotation log too
    c = V[:, ids].mean(1)
    off2, off6 = FOOT.mean(0) - c[2], P2.mean(0) - c[6]
    for k in (3, 4, 5):
        w = (k - 2) / 4
        pos, R = tg[k]["foot"]
        np.testing.assert_allclose(pos, c[k] + (1 - w) * off2 + w * off6, atol=1e-12)
        np.testing.assert_allclose(Rotation.from_matrix(R).as_rotvec(), w * Rotation.from_matrix(R2).as_rotvec(),
                                   atol=1e-9)
    # held outside the footprints: the correction of the first (frame 1) and the last (frame 7) planted frame
    np.testing.assert_allclose(tg[0]["foot"][0], c[0] + FOOT.mean(0) - c[1], atol=1e-12)
    np.testing.assert_allclose(tg[8]["foot"][0], c[8] + P2.mean(0) - c[7], atol=1e-12)
    np.testing.assert_allclose(tg[8]["foot"][1], R2, atol=1e-9)
    sparse = footprint_targets(seq, {"foot": ids}, fps, dense=False)
    assert sorted(sparse) == [1, 2, 6, 7]
    # a two-vertex handle does not turn
    two = footprint_targets(seq, {"foot": [0, 1]}, {"foot": [Footprint("foot", 1, 1, FOOT[:2].mean(0), R2,
                                                                        FOOT[:2])]}, dense=False)
    np.testing.assert_array_equal(two[1]["foot"][1], np.eye(3))


def test_keyed_targets_spread_sparse_keys():
    T = 7
    V = np.stack([np.concatenate([FOOT + [0.1 * k, 0, 0], [[0, 2.0, 0]]]) for k in range(T)])
    seq = MeshSequence(V, [[0, 1, 2], [1, 3, 2], [2, 3, 4]])
    c = V[:, [4]].mean(1)
    R = Rotation.from_euler("x", 40, degrees=True).as_matrix()
    out = keyed_targets(seq, {"head": [4]}, {5: {"head": (c[5] + [0, 1.0, 0], R)}, 1: {"head": (c[1], None)}})
    for k in range(T):
        pos, Rk = out[k]["head"]
        w = min(max((k - 1) / 4, 0.0), 1.0)
        np.testing.assert_allclose(pos, c[k] + [0, w, 0], atol=1e-12)
        np.testing.assert_allclose(Rotation.from_matrix(Rk).as_rotvec(), w * Rotation.from_matrix(R).as_rotvec(),
                                   atol=1e-9)


def test_foot_skate_is_the_largest_distance_from_the_mean_centroid():
    T = 5
    V = np.stack([FOOT + [0.1 * k * k, 0, 0] for k in range(T)])
    seq = MeshSequence(V, [[0, 1, 2], [1, 3, 2]])
    c = V.mean(1)[1:4, 0]
    assert foot_skate(seq, [0, 1, 2, 3], fp(1, 3)) == pytest.approx(np.abs(c - c.mean()).max())
