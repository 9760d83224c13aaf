"""The handle layer's contract (paper §2's handles): every error names the handle, the target field and
what was expected; an anchored solve reports the same fields as the plain Deformer's.

Also checked against a hand-derived case: a handle anchored at one of its vertices on an octahedron
moved by a pure translation comes out translated (the handle rotation near the identity), its anchor exact.
"""

import numpy as np
import pytest

from meshseq.core.errors import UsageError
from meshseq.deform import Anchor, HandleDeformer, Rigid

V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
H = {"a": [0, 2], "b": [1, 3]}


@pytest.fixture(scope="module")
def hd():
    return HandleDeformer(V, F, H)


@pytest.mark.parametrize("handles,msg", [
    ({}, "handles: expected a non-empty dict of name -> vertex ids"),
    ([1, 2], "handles: expected a non-empty dict of name -> vertex ids"),
    ({"a": [0], "b": []}, "handles.b: expected at least one vertex, got none"),
    ({"a": [0, 1], "b": [1, 2]}, "handles: expected disjoint handles, got vertex 1 in 'a' and 'b'"),
    ({"a": [0, 6]}, "handles.a: expected vertex ids in [0, 6), got 6"),
])
def test_handle_errors(handles, msg):
    with pytest.raises(UsageError) as e:
        HandleDeformer(V, F, handles)
    assert str(e.value) == msg


@pytest.mark.parametrize("targets,msg", [
    ([1], "targets: expected a dict of handle name -> Rigid or Anchor, got list"),
    ({"c": Rigid()}, "targets: unknown handle 'c' (have ['a', 'b'])"),
    ({"a": Rigid(center=[0, 1])}, "targets.a.center: expected 3 finite numbers, got [0, 1]"),
    ({"a": Rigid(translation=[0, np.nan, 0])}, "targets.a.translation: expected 3 finite numbers, got [0.0, nan, 0.0]"),
    ({"a": Rigid(rotation=np.eye(2))}, "targets.a.rotation: expected a (3, 3) rotation matrix, got shape (2, 2)"),
    ({"a": Rigid(rotation=-np.eye(3))},
     "targets.a.rotation: expected a proper rotation (R^T R = I, det R = 1), got det -1"),
    ({"b": Anchor(position=[1, 2])}, "targets.b.position: expected 3 finite numbers, got [1, 2]"),
    ({"b": Anchor(position=[0, 0, 0], vertex=0)}, "targets.b.vertex: expected a vertex of handle 'b', got 0"),
    ({"a": "up"}, "targets.a: expected Rigid or Anchor, got str"),
])
def test_target_errors(hd, targets, msg):
    with pytest.raises(UsageError) as e:
        hd.solve(targets)
    assert str(e.value) == msg


def test_rigid_about_a_given_centre(hd):
    a = np.deg2rad(90)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    r = hd.solve({"a": Rigid(rotation=R, center=[0.0, 0.0, 0.0], translation=[0, 0, 0.5])}, iterations=0)
    np.testing.assert_allclose(r.vertices[[0, 2]], V[[0, 2]] @ R.T + [0, 0, 0.5], atol=1e-12)


def test_an_anchored_translation_is_exact_and_reported(hd):
    shift = np.array([0.0, 0.0, 0.3])
    r = hd.solve({"b": Anchor(position=V[3] + shift, vertex=3), "a": Rigid(translation=shift)}, iterations=20,
                 tol=1e-12)
    # the translated mesh is the minimum (energy 0); ALS from the rest start gets there to 1e-3 (measured 7e-4)
    np.testing.assert_allclose(r.vertices, V + shift, atol=2e-3)
    np.testing.assert_allclose(r.handle_rotations["b"], np.eye(3), atol=2e-3)
    np.testing.assert_allclose(r.vertices[3], V[3] + shift, atol=1e-12)  # the anchor vertex is exact
    assert set(r.handle_rotations) == {"b"}
    assert set(r.timings) == {"init", "solve", "per_iteration"}
    assert r.timings["per_iteration"] == pytest.approx(r.timings["solve"] / max(r.iterations, 1))
    assert r.method == "als" and not r.converged and r.iterations == 20  # tol 1e-12: ran them all
    assert len(r.energies) == r.iterations
    # anchored at the centroid (no vertex): the handle's centroid goes to the position
    r = hd.solve({"b": Anchor(position=V[[1, 3]].mean(0) + shift)}, iterations=5)
    np.testing.assert_allclose(r.vertices[[1, 3]].mean(0), V[[1, 3]].mean(0) + shift, atol=1e-12)


def test_an_identity_anchor_converges_at_once(hd):
    r = hd.solve({"b": Anchor(position=V[[1, 3]].mean(0))}, iterations=10)
    assert r.converged and r.iterations == 1
    np.testing.assert_allclose(r.vertices, V, atol=1e-12)
