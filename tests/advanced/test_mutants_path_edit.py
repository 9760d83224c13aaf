"""Path editing (paper §4.2) against rigid-body geometry written out.

A rigid tetrahedron slides along +x at constant speed.  Sent along a new straight path in +z, every
frame must be the same rigid motion of the input (a quarter turn about up that takes the old line onto the
new one), its centroid on the new path at the arc length it had travelled (``keep_speed``) or at that
length scaled to cover the new path exactly (``scale``).  A footprint moved by the frames' transforms and
averaged is the rigid pose those transforms give it.
"""

import numpy as np
import pytest

from meshseq.core.errors import ConstraintError
from meshseq.modes.footprints.detect import Footprint
from meshseq.modes.path.edit import fit_original_path, transform_along_path, transform_footprints
from meshseq.sequence import MeshSequence

TET = np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
FACES = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
T = 11
SPEED = 0.1


def sliding():
    return MeshSequence(np.stack([TET + [SPEED * k, 0, 0] for k in range(T)]), FACES)




def rot_y(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


@pytest.mark.parametrize("timing,end", [("keep_speed", SPEED * (T - 1)), ("scale", 2.0)])
def test_a_slide_sent_along_a_new_line_is_turned_rigidly_and_keeps_its_timing(timing, end):
    seq = sliding()
    new_points = np.array([[0.5, 0.0], [0.5, 2.0]])  # ground coordinates (x, z): along +z from (0.5, 0, 0)
    moved, info = transform_along_path(seq, new_points, smoothing=0.0, timing=timing)
    Rq = rot_y(-90)  # +x onto +z
    np.testing.assert_allclose(Rq @ [1, 0, 0], [0, 0, 1], atol=1e-12)
    c0 = seq.vertices.mean(1)
    for k in range(T):
        np.testing.assert_allclose(info.R[k], Rq, atol=1e-6)
    # the centroids on the new line, at the travelled (or scaled) arc length; height kept
    c = moved.vertices.mean(1)
    s = np.linspace(0.0, end, T)
    np.testing.assert_allclose(c[:, 0], 0.5, atol=1e-5)
    np.testing.assert_allclose(c[:, 2], s, atol=1e-4)
    np.testing.assert_allclose(c[:, 1], c0[:, 1], atol=1e-9)
    # every frame is the input frame moved rigidly by (R, t)
    for k in range(T):
        np.testing.assert_allclose(moved.vertices[k], seq.vertices[k] @ info.R[k].T + info.t[k], atol=1e-12)
    np.testing.assert_allclose(info.s_new, s, atol=1e-4)
    np.testing.assert_allclose(info.s_original - info.s_original[0], SPEED * np.arange(T), atol=1e-4)
    d = info.to_dict()
    assert d["original_length"] == pytest.approx(SPEED * (T - 1), rel=1e-4)
    assert d["new_length"] == pytest.approx(2.0, rel=1e-6)
    assert d["arc_length_start_end"] == pytest.approx([0.0, end], abs=1e-4)


def test_a_sequence_that_does_not_travel_is_refused():
    seq = MeshSequence(np.stack([TET + [0.0, 0.01 * k, 0] for k in range(T)]), FACES)  # moves up only
    with pytest.raises(ConstraintError, match="the sequence's centroid barely moves on the ground"):
        fit_original_path(seq)


def test_the_original_path_is_through_the_ground_centroids():
    seq = sliding()
    seq = seq.replace(vertices=seq.vertices + [0, 3.0, 0])  # height does not matter
    path, c = fit_original_path(seq, smoothing=0.0)
    np.testing.assert_allclose(c, seq.vertices.mean(1), atol=1e-12)
    assert path.length == pytest.approx(SPEED * (T - 1), rel=1e-4)
    np.testing.assert_allclose(path.position([0.0])[0], [c[0, 0], 0, c[0, 2]], atol=1e-6)
    up_z, _ = fit_original_path(MeshSequence(np.stack([TET + [SPEED * k, 0, 5.0] for k in range(T)]), FACES),
                                up="+Z", smoothing=0.0)
    np.testing.assert_allclose(up_z.position([0.0])[0, 2], 0.0, atol=1e-9)


def test_footprints_follow_their_frames_transforms():
    seq = sliding()
    moved, info = transform_along_path(seq, np.array([[0.5, 0.0], [0.5, 2.0]]), smoothing=0.0)
    fp = Footprint("foot", 2, 4, TET.mean(0), np.eye(3), TET.copy())
    out = transform_footprints({"foot": [fp], "none": []}, info)
    assert out["none"] == []
    (g,) = out["foot"]
    assert (g.handle, g.start, g.end) == ("foot", 2, 4)
    W = np.mean([TET @ info.R[k].T + info.t[k] for k in range(2, 5)], axis=0)
    np.testing.assert_allclose(g.vertices, W, atol=1e-9)  # the transforms share R: the mean pose is rigid
    np.testing.assert_allclose(g.position, W.mean(0), atol=1e-9)
    np.testing.assert_allclose(g.rotation, info.R[3], atol=1e-6)
    # a two-vertex footprint is translated only
    fp2 = Footprint("toe", 0, 1, TET[:2].mean(0), rot_y(10), TET[:2].copy())
    (g2,) = transform_footprints({"toe": [fp2]}, info)["toe"]
    W2 = np.mean([TET[:2] @ info.R[k].T + info.t[k] for k in range(0, 2)], axis=0)
    np.testing.assert_allclose(g2.vertices - g2.vertices.mean(0), TET[:2] - TET[:2].mean(0), atol=1e-12)
    np.testing.assert_allclose(g2.position, W2.mean(0), atol=1e-9)
    np.testing.assert_allclose(g2.rotation, rot_y(10), atol=1e-12)


def test_edit_path_without_footprints_is_the_rigid_transform():
    from meshseq.modes.path.edit import edit_path

    seq = sliding()
    pts = np.array([[0.5, 0.0], [0.5, 2.0]])
    out, report = edit_path(seq, pts, {"foot": [0, 1, 2]}, smoothing=0.0)  # the foot slides: no footprint
    moved, info = transform_along_path(seq, pts, smoothing=0.0)
    np.testing.assert_array_equal(out.vertices, moved.vertices)
    assert report == {"footprints": 0, "path": info.to_dict()}
    # the up axis reaches the path transform: with +Z up the same slide goes along the new line in (x, y)
    seq_z = MeshSequence(np.stack([TET + [SPEED * k, 0, 0] for k in range(T)]), FACES)
    out_z, rep_z = edit_path(seq_z, pts, {}, up="+Z", smoothing=0.0)
    c = out_z.vertices.mean(1)
    np.testing.assert_allclose(c[:, 0], 0.5, atol=1e-5)
    np.testing.assert_allclose(c[:, 1], np.linspace(0, SPEED * (T - 1), T), atol=1e-4)


def test_edit_path_plants_the_footprints_and_reports_them():
    from meshseq.modes.path.edit import edit_path

    # the foot (vertices 0-2) stands still for frames 0-4 while the tip (3) swings; then everything slides
    Vs = []
    for k in range(T):
        V = TET.copy()
        if k <= 4:
            V[3] += [0.02 * k, 0, 0]
        else:
            V = V + [SPEED * (k - 4), 0, 0]
            V[3] += [0.08, 0, 0]
        Vs.append(V)
    seq = MeshSequence(np.stack(Vs), FACES)
    pts = np.array([[0.0, 0.0], [0.0, 1.0]])
    out, report = edit_path(seq, pts, {"foot": [0, 1, 2]}, smoothing=0.0, detect={"min_frames": 3})
    assert "path" in report and report["path"]["new_length"] == pytest.approx(1.0, rel=1e-6)
    (fp,) = report["footprints"]["foot"]
    assert (fp["start"], fp["end"]) == (0, 4)
    # the planted foot is where the averaged footprint puts it, on every footprint frame
    for k in range(0, 5):
        np.testing.assert_allclose(out.vertices[k, :3].mean(0), fp["position"], atol=1e-6)
