"""Exact tests of the renderer's numpy helpers: camera fit, normals, frame picking, sizes."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.errors import UsageError
from meshseq.render.camera import fit_camera, parse_size, pick_frames, vertex_normals, video_size

BOXES = [
    ([0, 0, 0], [1, 1, 1]),
    ([0, 0, 0], [10, 1, 1]),      # a long walk along x
    ([-1, 0, -8], [1, 2, 3]),     # along z
    ([0, 0, 0], [3, 0, 2]),       # flat (a cloth lying on the ground)
    ([5, 5, 5], [5.001, 9, 5.001]),  # a thin pole
]


def _project(cam, P, aspect):
    fwd = cam.focal_point - cam.position
    fwd /= np.linalg.norm(fwd)
    up = cam.view_up / np.linalg.norm(cam.view_up)
    right = np.cross(fwd, up)
    q = P - cam.position
    depth = q @ fwd
    tv = np.tan(np.radians(cam.view_angle) / 2)
    return (q @ right) / (depth * tv * aspect), (q @ up) / (depth * tv), depth


@pytest.mark.parametrize("lo,hi", BOXES)
@pytest.mark.parametrize("aspect", [4 / 3, 1.0, 0.5, 2 * 4 / 3])
def test_fit_camera_sees_every_corner(lo, hi, aspect):
    cam = fit_camera(lo, hi, aspect)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    x, y, depth = _project(cam, corners, aspect)
    assert np.all(depth > 0)
    assert np.all(np.abs(x) <= 1 + 1e-9) and np.all(np.abs(y) <= 1 + 1e-9)
    # tight: some corner reaches near the border (not framed from far away)
    assert max(np.abs(x).max(), np.abs(y).max()) > 0.8


def test_fit_camera_up_and_above():
    cam = fit_camera([0, 0, 0], [4, 1, 1], 4 / 3)
    fwd = cam.focal_point - cam.position
    assert abs(np.dot(fwd, cam.view_up)) < 1e-9          # orthogonal view-up
    assert cam.view_up[1] > 0.8                          # +Y is up on screen
    assert cam.position[1] > cam.focal_point[1]          # looking slightly down
    # looks across the long (x) side: the camera stands off in z
    assert abs(cam.position[2] - cam.focal_point[2]) > abs(cam.position[0] - cam.focal_point[0])


def test_vertex_normals_tetra(tetra):
    V, F = tetra
    N = vertex_normals(V, F)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0)
    centroid = V.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", N, V - centroid) > 0)   # outward for this winding
    np.testing.assert_allclose(N[0], -np.ones(3) / np.sqrt(3))


def test_vertex_normals_isolated_vertex_is_zero(two_triangles):
    V, F = two_triangles
    V = np.vstack([V, [[5.0, 5, 5]]])
    N = vertex_normals(V, F)
    np.testing.assert_allclose(N[:4], [[0, 0, 1]] * 4)
    np.testing.assert_array_equal(N[4], 0)


@pytest.mark.parametrize(
    "kw,expected",
    [
        (dict(count=4), [0, 16, 31, 47]),
        (dict(count=1), [0]),
        (dict(count=100), list(range(48))),
        (dict(frames="10:20", count=2), [10, 19]),
        (dict(frames="0:10:3"), [0, 3, 6, 9]),
        (dict(frames=":3"), [0, 1, 2]),
        (dict(frames="-2:"), [46, 47]),
        (dict(at=[0, 10, -1]), [0, 10, 47]),
        (dict(frame=5), [5]),
        (dict(frame=-1), [47]),
        (dict(), list(range(48))),
    ],
)
def test_pick_frames(kw, expected):
    assert pick_frames(48, **kw) == expected


@pytest.mark.parametrize(
    "kw",
    [
        dict(frame=48),
        dict(at=[0, 99]),
        dict(at=[]),
        dict(frames="5:5"),
        dict(frames="a:b"),
        dict(frames="1:2:3:4"),
        dict(count=0),
        dict(frame=1, frames="0:3"),
        dict(at=[1], count=3),
    ],
)
def test_pick_frames_errors(kw):
    with pytest.raises(UsageError):
        pick_frames(48, **kw)


def test_parse_size():
    assert parse_size("640x480") == (640, 480)
    assert parse_size("64X48") == (64, 48)
    assert parse_size((32, 16)) == (32, 16)
    for bad in ["640", "axb", "0x10", "10x99999", "1x2x3"]:
        with pytest.raises(UsageError, match="--size"):
            parse_size(bad)


def test_video_size_multiple_of_16():
    for w, h in [(640, 480), (650, 470), (8, 8), (100, 75)]:
        vw, vh = video_size((w, h))
        assert vw % 16 == 0 and vh % 16 == 0 and vw >= 16 and vh >= 16
        assert 0 <= vw - w < 16 and 0 <= vh - h < 16


def test_offscreen_probe_reports_a_reason(monkeypatch):
    import meshseq.render.scene as scene

    class Done:
        returncode = 1
        stderr = "noise\nlibOSMesa not found\n"

    monkeypatch.setattr(scene.subprocess, "run", lambda *a, **k: Done())
    scene.offscreen_available.cache_clear()
    try:
        assert scene.offscreen_available() == (False, "libOSMesa not found")
    finally:
        scene.offscreen_available.cache_clear()


from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@given(n=st.integers(1, 500), count=st.integers(1, 40), a=st.integers(-600, 600), b=st.integers(-600, 600))
def test_pick_frames_properties(n, count, a, b):
    try:
        out = pick_frames(n, count=count, frames=f"{a}:{b}")
    except UsageError:
        assert len(range(n)[a:b]) == 0          # only an empty range is refused
        return
    window = list(range(n)[a:b])
    assert 1 <= len(out) <= count and len(out) == min(count, len(window))
    assert out == sorted(set(out)) and set(out) <= set(window)
    assert out[0] == window[0] and (len(out) == 1 or out[-1] == window[-1])
