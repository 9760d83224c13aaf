"""Ground paths (paper §4.2) against closed-form geometry: a straight line and a circular arc.

Arc length, positions, unit tangents (perpendicular to the radius on a circle), frames ``(t, up, t × up)``,
the continuation along the end tangents, nearest-point projection and distance are written out for the
two curves; ``frame_transforms`` must carry one path's frame and point onto the other's.  The path-file
reader's errors name the file, the line and what was expected.
"""

import numpy as np
import pytest

from meshseq.core.errors import FormatError, UsageError
from meshseq.modes.path.curves import GroundPath, frame_transforms, ground_points, read_points

R0 = 2.0
ARC = np.pi / 2  # a quarter circle


def quarter_circle(n=60, up="+Y"):
    a = np.linspace(0, ARC, n)
    return np.stack([R0 * np.cos(a), R0 * np.sin(a)], 1)  # ground coordinates (e1, e2)


def test_ground_points_project_along_up_and_lift_2d_coordinates():
    P = np.array([[1.0, 5.0, 2.0], [-1.0, -3.0, 0.5]])
    np.testing.assert_allclose(ground_points(P, "+Y"), [[1, 0, 2], [-1, 0, 0.5]])
    np.testing.assert_allclose(ground_points(P, "+Z"), [[1, 5, 0], [-1, -3, 0]])
    G = ground_points(np.array([[1.0, 2.0]]), "+Y")
    assert abs(G[0, 1]) == 0 and np.linalg.norm(G[0]) == pytest.approx(np.sqrt(5))
    with pytest.raises(UsageError, match=r"path points: expected \(k, 2\) or \(k, 3\) numbers, got shape \(3,\)"):
        ground_points([1.0, 2.0, 3.0])
    with pytest.raises(UsageError, match=r"got shape \(2, 4\)"):
        ground_points(np.zeros((2, 4)))


def test_a_straight_path():
    p = GroundPath.fit(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [4, 0, 0]]))
    assert p.length == pytest.approx(4.0, rel=1e-6)
    np.testing.assert_allclose(p.position([0.0, 1.0, 2.5, 4.0]), [[0, 0, 0], [1, 0, 0], [2.5, 0, 0], [4, 0, 0]],
                               atol=1e-5)
    # beyond the ends: along the end tangents
    np.testing.assert_allclose(p.position([-1.5, 5.0]), [[-1.5, 0, 0], [5, 0, 0]], atol=1e-5)
    np.testing.assert_allclose(p.position([p.length + 1.0]), [[p.length + 1.0, 0, 0]], atol=1e-5)  # one unit past
    np.testing.assert_allclose(p.tangent([0.0, 2.0, 9.0]), np.tile([1.0, 0, 0], (3, 1)), atol=1e-6)
    F = p.frames([1.0])[0]
    np.testing.assert_allclose(F[:, 0], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(F[:, 1], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(F[:, 2], np.cross([1, 0, 0], [0, 1, 0]), atol=1e-6)
    np.testing.assert_allclose(p.project(np.array([[2.2, 7.0, 0.3], [-3, 0, 0], [9, 0, 0]])), [2.2, 0, 4], atol=1e-4)
    np.testing.assert_allclose(p.distance(np.array([[2.0, 9.0, 0.5], [-1.0, 0, 0]])), [0.5, 1.0], atol=1e-3)


def test_duplicate_points_are_dropped_and_too_few_are_an_error():
    p = GroundPath.fit(np.array([[0.0, 0, 0], [0, 0, 0], [3, 0, 0], [3, 0, 0]]))
    assert p.length == pytest.approx(3.0, rel=1e-6)
    with pytest.raises(UsageError, match="path: expected at least 2 distinct points, got 1"):
        GroundPath.fit(np.array([[1.0, 0, 1], [1.0, 5, 1]]))


def test_a_circular_arc():
    p = GroundPath.fit(quarter_circle())
    assert p.length == pytest.approx(R0 * ARC, rel=1e-4)
    s = np.linspace(0, p.length, 7)
    a = s / R0
    want = np.stack([R0 * np.cos(a), np.zeros_like(a), R0 * np.sin(a)], 1)  # e1 = x, e2 = z for +Y up
    X = p.position(s)
    np.testing.assert_allclose(np.linalg.norm(X[:, [0, 2]], axis=1), R0, atol=1e-4)
    np.testing.assert_allclose(X, want, atol=2e-3)
    T = p.tangent(s)
    np.testing.assert_allclose(np.linalg.norm(T, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", T, X), 0.0, atol=5e-3)  # perpendicular to the radius
    np.testing.assert_allclose(T, np.stack([-np.sin(a), np.zeros_like(a), np.cos(a)], 1), atol=5e-3)
    F = p.frames(s)
    np.testing.assert_allclose(np.linalg.det(F), 1.0, atol=1e-9)
    np.testing.assert_allclose(F[:, :, 2], np.cross(T, [0, 1, 0]), atol=1e-12)
    # nearest points: a point at radius 3 and angle 30 degrees projects to arc length R0 * pi/6
    q = np.array([[3 * np.cos(np.pi / 6), 1.0, 3 * np.sin(np.pi / 6)]])
    assert p.project(q)[0] == pytest.approx(R0 * np.pi / 6, abs=2e-3)
    assert p.distance(q)[0] == pytest.approx(1.0, abs=1e-3)
    # the spline parameter and arc length tables invert each other
    u = p.param_at(s)
    np.testing.assert_allclose(p.arclength_at(u), s, atol=1e-9)
    assert p.param_at([-1.0])[0] == 0.0 and p.param_at([p.length + 1])[0] == pytest.approx(1.0)


def test_smoothing_allows_a_deviation():
    rng = np.random.default_rng(2)
    G = quarter_circle(40) + rng.normal(scale=0.02, size=(40, 2))
    exact = GroundPath.fit(G)
    smooth = GroundPath.fit(G, smoothing=0.05)
    # interpolating: through every point; smoothed: shorter (the noise is not followed), still near the circle
    assert smooth.length < exact.length
    X = smooth.position(np.linspace(0, smooth.length, 50))
    np.testing.assert_allclose(np.linalg.norm(X[:, [0, 2]], axis=1), R0, atol=0.05)


def test_frame_transforms_carry_a_frame_and_its_point():
    a = GroundPath.fit(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]))
    b = GroundPath.fit(quarter_circle())
    sa, sb = np.array([0.5, 2.0]), np.array([1.0, 2.5])
    R, t = frame_transforms(a, sa, b, sb)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", R, a.position(sa)) + t, b.position(sb), atol=1e-12)
    np.testing.assert_allclose(R @ a.frames(sa), b.frames(sb), atol=1e-12)
    np.testing.assert_allclose(R @ [0, 1, 0], np.tile([0, 1, 0], (2, 1)), atol=1e-9)  # about the up axis


def test_read_points_csv_json_and_errors(tmp_path):
    (tmp_path / "p.csv").write_text("x,z\n0,0\n1;2\n# note\n\n3\t4\n")
    np.testing.assert_array_equal(read_points(tmp_path / "p.csv"), [[0, 0], [1, 2], [3, 4]])
    (tmp_path / "p.txt").write_text("0,0,1\n1,2,3\n")
    assert read_points(tmp_path / "p.txt").shape == (2, 3)
    (tmp_path / "a.json").write_text("[[0, 0], [1, 1]]")
    np.testing.assert_array_equal(read_points(tmp_path / "a.json"), [[0, 0], [1, 1]])
    (tmp_path / "o.json").write_text('{"points": [[0, 0, 0], [1, 1, 1], [2, 2, 2]]}')
    assert read_points(tmp_path / "o.json").shape == (3, 3)
    cases = {
        "missing.csv": (None, "path file not found"),
        "bad.json": ("[[0, 0], [1", "expected JSON, got a syntax error"),
        "flat.json": ("[1, 2, 3]", "expected a list of points of 2 or 3 numbers, got shape (3,)"),
        "obj.json": ('{"pts": []}', "expected a list of points of 2 or 3 numbers, got shape ()"),
        "text.json": ('[["a", "b"], [1, 2]]', "expected a list of points of 2 or 3 numbers, got shape (0,)"),
        "words.csv": ("0,0\n1,a\n", "expected numbers, got '1,a'"),
        "cols.csv": ("0,0\n1,2,3\n", "expected 2 or 3 columns like the first row, got 3"),
        "four.csv": ("0,0,0,0\n", "expected 2 or 3 columns like the first row, got 4"),
        "one.csv": ("0,0\n", "expected at least 2 path points, got 1"),
        "nan.csv": ("0,0\nnan,1\n", "expected finite coordinates, got NaN or inf"),
        "p.xyz": ("0 0\n1 1\n", "expected a .csv or .json path file, got '.xyz'"),
        "noext": ("0,0\n1,1\n", "expected a .csv or .json path file, got 'no extension'"),
    }
    for name, (text, msg) in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(FormatError) as e:
            read_points(tmp_path / name)
        assert msg in str(e.value), (name, str(e.value))
        assert name in str(e.value)
    with pytest.raises(FormatError) as e:
        read_points(tmp_path / "words.csv")
    assert ":2" in str(e.value) or "line 2" in str(e.value)
