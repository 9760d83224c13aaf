"""Exact and invariant tests of the advanced building blocks (no solver involved)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshseq.advanced.curves import GroundPath, frame_transforms, read_points
from meshseq.advanced.footprints import detect_footprints, handle_trajectory, still_intervals
from meshseq.advanced.signal import cartoon_filter, convolve_reflect, gaussian_smooth, log_kernel
from meshseq.advanced.terrain import BumpsTerrain, MeshTerrain, PlaneTerrain, SlopeTerrain, StairsTerrain, make_terrain
from meshseq.advanced.transforms import axis_angle_matrix, rotation_between, similarity_fit, up_basis
from meshseq.errors import ConstraintError, FormatError, UsageError

#: exact arithmetic up to round-off
EXACT = 1e-9


def _random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# --- transforms -----------------------------------------------------------------
def test_similarity_fit_recovers_a_random_similarity(rng):
    P = rng.normal(size=(30, 3))
    R = _random_rotation(rng)
    Q = 1.7 * P @ R.T + [0.3, -2.0, 5.0]
    s, R2, t = similarity_fit(P, Q, scale=True)
    assert abs(s - 1.7) < EXACT and np.allclose(R2, R, atol=EXACT) and np.allclose(t, [0.3, -2.0, 5.0], atol=EXACT)
    s, R3, _ = similarity_fit(P, Q, scale=False)
    assert s == 1.0 and np.allclose(R3, R, atol=1e-6) and np.linalg.det(R3) > 0


def test_similarity_fit_never_returns_a_reflection(rng):
    P = rng.normal(size=(20, 3))
    _, R, _ = similarity_fit(P, P * [1, 1, -1])
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_rotation_between_and_up_basis(rng):
    a = rng.normal(size=(10, 3))
    b = rng.normal(size=(10, 3))
    R = rotation_between(a, b)
    got = np.einsum("kij,kj->ki", R, a / np.linalg.norm(a, axis=1, keepdims=True))
    assert np.allclose(got, b / np.linalg.norm(b, axis=1, keepdims=True), atol=EXACT)
    assert np.allclose(rotation_between([0, 1, 0], [0, -1, 0]) @ [0, 1, 0], [0, -1, 0])
    u, e1, e2 = up_basis("+Z")
    assert u.tolist() == [0, 0, 1] and e1.tolist() == [1, 0, 0] and e2.tolist() == [0, 1, 0]
    with pytest.raises(UsageError, match="up"):
        up_basis("Y")


# --- footprints -----------------------------------------------------------------
def test_still_intervals_exact_cases():
    c = np.zeros((20, 3))
    c[5:10, 0] = np.arange(1, 6)
    c[10:, 0] = 5
    assert still_intervals(c, 10.0, 0.01, min_frames=3) == [(0, 4), (9, 19)]
    assert still_intervals(c, 10.0, 0.01, min_frames=12) == []
    # a one-frame jitter inside a stance is bridged by merge_gap
    c2 = np.zeros((12, 3))
    c2[6, 0] = 0.05
    assert still_intervals(c2, 1.0, 0.01, min_frames=3, merge_gap=1) == [(0, 11)]
    assert still_intervals(c2, 1.0, 0.01, min_frames=3, merge_gap=0) == [(0, 5), (7, 11)]


def test_footprints_match_the_biped_stance_phases(biped):
    seq, truth = biped
    for foot in ("foot_l", "foot_r"):
        got = [(f.start, f.end) for f in detect_footprints(seq, seq.groups[foot], foot, min_frames=3)]
        want = [iv for iv in truth[foot] if iv[1] - iv[0] + 1 >= 3]
        assert len(got) == len(want)
        for (a, b), (c, d) in zip(got, want):
            assert abs(a - c) <= 1 and abs(b - d) <= 1


def test_footprint_pose_is_rigid_and_at_the_mean(biped):
    seq, _ = biped
    ids = seq.groups["foot_l"]
    fp = detect_footprints(seq, ids, "foot_l")[0]
    assert np.allclose(fp.position, seq.vertices[fp.start:fp.end + 1, ids].mean((0, 1)), atol=EXACT)
    assert np.allclose(fp.rotation.T @ fp.rotation, np.eye(3), atol=EXACT)
    d0 = np.linalg.norm(seq.vertices[0, ids][:, None] - seq.vertices[0, ids][None], axis=-1)
    d1 = np.linalg.norm(fp.vertices[:, None] - fp.vertices[None], axis=-1)
    assert np.allclose(d0, d1, atol=EXACT)
    assert fp.to_dict()["frames"] == fp.end - fp.start + 1


def test_handle_trajectory_recovers_a_rigid_motion(rng):
    P = rng.normal(size=(15, 3))
    P -= P.mean(0)
    Rs = [axis_angle_matrix([0, 1, 0], 10.0 * k) for k in range(5)]
    Vs = np.stack([P @ R.T + [k, 0, 0] for k, R in enumerate(Rs)])
    c, R = handle_trajectory(Vs, np.arange(15))
    assert np.allclose(R, np.stack(Rs), atol=EXACT)
    assert np.allclose(c - c[0], [[k, 0, 0] for k in range(5)], atol=EXACT)


def test_detect_footprints_rejects_bad_ids(biped):
    seq, _ = biped
    with pytest.raises(UsageError, match="out of range"):
        detect_footprints(seq, [10**6], "x")


# --- mixing ---------------------------------------------------------------------
def test_align_trajectory_recovers_a_similarity_and_degrades_gracefully(rng):
    from meshseq.advanced.mixing import align_trajectory

    src = np.cumsum(rng.normal(size=(25, 3)), axis=0)
    R = _random_rotation(rng)
    dst = 0.6 * src @ R.T + [1.0, -2.0, 0.5]
    s, R2, t = align_trajectory(src, dst, "similarity")
    assert abs(s - 0.6) < EXACT and np.allclose(R2, R, atol=EXACT) and np.allclose(t, [1.0, -2.0, 0.5], atol=EXACT)
    s, R3, _ = align_trajectory(src, dst, "rigid")
    assert s == 1.0 and np.allclose(R3.T @ R3, np.eye(3), atol=EXACT)
    assert align_trajectory(src, dst, "none")[0] == 1.0
    # a straight-line source fixes no rotation: translation only, centroids matched
    line = np.outer(np.arange(10.0), [1.0, 0.0, 0.0])
    s, R4, t4 = align_trajectory(line, line @ R.T + 3.0, "similarity")
    assert s == 1.0 and np.array_equal(R4, np.eye(3))
    assert np.allclose(line.mean(0) + t4, (line @ R.T + 3.0).mean(0), atol=EXACT)


def test_resample_trajectory_keeps_ends_and_lines():
    from meshseq.advanced.mixing import resample_trajectory

    c = np.outer(np.arange(7.0), [0.5, 0.0, -1.0])  # uniform motion along a line
    Rs = np.stack([axis_angle_matrix([0, 1, 0], 10.0 * k) for k in range(7)])
    cn, Rn = resample_trajectory(c, Rs, 13)
    assert np.allclose(cn, np.outer(np.linspace(0, 6, 13), [0.5, 0.0, -1.0]), atol=EXACT)
    assert np.allclose(Rn[0], Rs[0], atol=EXACT) and np.allclose(Rn[-1], Rs[-1], atol=EXACT)
    assert np.allclose(Rn[::2], Rs, atol=EXACT)  # every other frame is a source frame
    assert np.allclose(Rn[1::2], [axis_angle_matrix([0, 1, 0], 10.0 * k + 5.0) for k in range(6)], atol=EXACT)
    assert np.allclose(np.swapaxes(Rn, 1, 2) @ Rn, np.eye(3), atol=EXACT)
    same_c, same_R = resample_trajectory(c, Rs, 7)
    assert np.array_equal(same_c, c) and np.array_equal(same_R, Rs)


# --- terrains -------------------------------------------------------------------
def test_builtin_terrain_heights_and_normals():
    P = np.array([[-1.0, 5, 0], [0.1, 5, 0], [0.45, 5, 0], [2.0, 5, 0]])
    st = StairsTerrain(step_height=0.1, step_depth=0.3, start=0.0, steps=3)
    assert np.allclose(st.height(P), [0.0, 0.1, 0.2, 0.3])
    assert np.allclose(st.normal(P), [[0, 1, 0]] * 4)
    sl = SlopeTerrain(angle_degrees=45.0, start=0.0)
    assert np.allclose(sl.height(P), [0, 0.1, 0.45, 2.0])
    assert np.allclose(sl.normal(P[2:]), [[-np.sqrt(0.5), np.sqrt(0.5), 0]] * 2)
    assert np.allclose(PlaneTerrain(0.25).project(P)[:, 1], 0.25)
    # stairs along -Z, up +Z
    sz = StairsTerrain(0.2, 0.5, direction=(0, -1, 0), up="+Z")
    assert np.allclose(sz.height(np.array([[0, 0.2, 3.0], [0, -0.2, 3.0], [0, -0.7, 3.0]])), [0, 0.2, 0.4])


def test_mesh_terrain_ray_casting_matches_the_analytic_bumps(rng):
    b = BumpsTerrain(amplitude=0.1, wavelength=1.0)
    V, F = b.to_mesh([-2, 0, -2], [2, 0, 2], resolution=161)
    m = MeshTerrain(V, F)
    P = rng.uniform(-1.9, 1.9, size=(500, 3))
    # piecewise-linear interpolation error of a sine with h = 4/160: below amp * (k h)^2 / 8
    assert np.abs(m.height(P) - b.height(P)).max() < 0.1 * (2 * np.pi * 0.025) ** 2 / 4
    assert np.all(np.einsum("ij,ij->i", m.normal(P), b.normal(P)) > 0.99)
    with pytest.raises(ConstraintError, match="no terrain under"):
        m.height(np.array([[10.0, 0, 0]]))


def test_mesh_terrain_takes_the_topmost_hit():
    # two stacked squares: y = 0 and y = 1
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]] + [[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]], float)
    F = np.array([[0, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6]])
    assert np.allclose(MeshTerrain(V, F).height(np.array([[0.3, 5, 0.6], [0.9, -3, 0.1]])), [1.0, 1.0])


def test_obj_terrain_from_a_file(tmp_path):
    p = tmp_path / "ramp.obj"
    p.write_text("v 0 0 0\nv 2 1 0\nv 2 1 2\nv 0 0 2\nf 1 3 2\nf 1 4 3\n")
    t = make_terrain({"kind": "obj", "file": "ramp.obj"}, base_dir=tmp_path)
    assert np.allclose(t.height(np.array([[1.0, 9, 1.0]])), [0.5])
    (tmp_path / "bad.obj").write_text("v 0 0\n")
    with pytest.raises(FormatError, match="bad.obj"):
        make_terrain({"kind": "obj", "file": str(tmp_path / "bad.obj")})


# --- curves ---------------------------------------------------------------------
def test_ground_path_arc_length_of_a_circle():
    th = np.linspace(0, np.pi, 60)
    p = GroundPath.fit(np.c_[np.cos(th), np.sin(th)])
    assert p.length == pytest.approx(np.pi, rel=1e-4)
    F = p.frames(np.linspace(0, p.length, 9))
    assert np.allclose(np.swapaxes(F, 1, 2) @ F, np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(F), 1.0)
    s = np.linspace(0, p.length, 7)
    assert np.allclose(p.project(p.position(s)), s, atol=1e-4)
    # beyond the end the path runs on along the tangent
    assert np.allclose(p.position([p.length + 1.0]), p.position([p.length]) + p.tangent([p.length]), atol=1e-6)


def test_frame_transforms_map_points_and_tangents():
    a = GroundPath.fit(np.array([[0.0, 0], [1, 0], [2, 0]]))
    b = GroundPath.fit(np.array([[0.0, 0], [0, 1], [0, 2]]))
    R, t = frame_transforms(a, [0.5, 1.5], b, [0.5, 1.5])
    moved = np.einsum("kij,kj->ki", R, a.position([0.5, 1.5])) + t
    assert np.allclose(moved, b.position([0.5, 1.5]), atol=1e-9)
    assert np.allclose(R[0] @ [1, 0, 0], [0, 0, 1], atol=1e-9)
    assert np.allclose(R[0] @ [0, 1, 0], [0, 1, 0], atol=1e-9)


def test_read_points_csv_and_json(tmp_path):
    (tmp_path / "p.csv").write_text("x,z\n0,0\n1,0.5\n2,1\n")
    assert read_points(tmp_path / "p.csv").shape == (3, 2)
    (tmp_path / "p.json").write_text(json.dumps({"points": [[0, 0, 0], [1, 0, 1]]}))
    assert read_points(tmp_path / "p.json").shape == (2, 3)
    (tmp_path / "bad.csv").write_text("0,0\n1,x\n")
    with pytest.raises(FormatError, match="bad.csv:2"):
        read_points(tmp_path / "bad.csv")
    (tmp_path / "one.json").write_text("[[0, 0]]")
    with pytest.raises(FormatError, match="at least 2"):
        read_points(tmp_path / "one.json")


# --- signal ---------------------------------------------------------------------
def test_filters_keep_constants_and_strength_zero(rng):
    X = rng.normal(size=(30, 3))
    assert np.array_equal(cartoon_filter(X, 2.0, 0.0), X)
    assert np.array_equal(gaussian_smooth(X, 2.0, 0.0), X)
    C = np.full((25, 2), 3.0)
    assert np.allclose(cartoon_filter(C, 3.0), C) and np.allclose(gaussian_smooth(C, 3.0), C)
    k = log_kernel(2.0)
    assert abs(k.sum()) < EXACT and np.allclose(k, k[::-1])


def test_cartoon_filter_exaggerates_a_bump_and_gaussian_flattens_it():
    t = np.arange(60.0)
    X = np.exp(-0.5 * ((t - 30) / 4) ** 2)[:, None]
    assert cartoon_filter(X, 3.0, 1.0).max() > X.max() * 1.02
    assert cartoon_filter(X, 3.0, 4.0).max() > cartoon_filter(X, 3.0, 1.0).max()
    Y = cartoon_filter(X, 3.0, 1.0)
    assert Y[10:20].min() < 0 and Y[40:50].min() < 0  # anticipation / follow-through dips
    assert gaussian_smooth(X, 3.0, 1.0).max() < X.max()


def test_reflect_padding_is_used_at_the_ends():
    X = np.arange(5.0)[:, None]
    out = convolve_reflect(X, np.array([0.5, 0.0, 0.5]))
    assert out[:, 0].tolist() == [1.0, 1.0, 2.0, 3.0, 3.0]
