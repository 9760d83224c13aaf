"""Handle layer: rigid handles, anchored handles with solved rotation, errors."""

import numpy as np
import pytest

from meshhelpers import cylinder
from meshseq.deform import Anchor, HandleDeformer, Rigid, deform_handles
from meshseq.errors import UsageError

MONO_RTOL = 1e-10


def _bar():
    V, F = cylinder(nu=16, nv=30, r=0.1)
    z = V[:, 2]
    return V, F, {"base": np.flatnonzero(z < 0.1), "top": np.flatnonzero(z > 0.9)}


def _rot(axis, th):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def test_rigid_handles_exact():
    V, F, H = _bar()
    R = _rot([1, 0, 0], 0.5)
    hd = HandleDeformer(V, F, H, "cotan")
    r = hd.solve({"top": Rigid(rotation=R, translation=[0.1, 0, 0])})
    P = V[H["top"]]
    c = P.mean(0)
    assert np.array_equal(r.vertices[H["top"]], (P - c) @ R.T + c + [0.1, 0, 0])
    assert np.array_equal(r.vertices[H["base"]], V[H["base"]])
    same = hd.solve({"top": Rigid(rotation=R, center=[0, 0, 0]), "base": Rigid(rotation=R, center=[0, 0, 0])}, init="two_pass")
    assert np.abs(same.vertices - V @ R.T).max() <= 1e-8


def test_anchor_rotation_solved():
    V, F, H = _bar()
    hd = HandleDeformer(V, F, H, "cotan")
    top = H["top"]
    goal = V[top].mean(0) + [0.4, 0.0, -0.2]
    r = hd.solve({"top": Anchor(position=goal)}, iterations=30, tol=0)
    e = np.asarray(r.energies)
    assert np.all(np.diff(e) <= MONO_RTOL * e[0])
    P, Q = r.vertices[top], V[top]
    assert np.abs(P.mean(0) - goal).max() <= 1e-12  # the centroid anchor lands exactly
    Rh = r.handle_rotations["top"]
    assert np.abs((Q - Q.mean(0)) @ Rh.T - (P - P.mean(0))).max() <= 1e-12  # moved rigidly
    assert np.degrees(np.arccos((np.trace(Rh) - 1) / 2)) > 10  # bends towards the goal
    assert Rh[0, 2] > 0  # rotation about +y carries +z towards +x
    fixed = hd.solve({"top": Rigid(translation=goal - V[top].mean(0))}, iterations=30, tol=0)
    assert e[-1] < fixed.energies[-1]  # solving the rotation does better than keeping it


def test_anchor_vertex_and_identity():
    V, F, H = _bar()
    hd = HandleDeformer(V, F, H)
    v = int(H["top"][3])
    r = hd.solve({"top": Anchor(position=V[v], vertex=v)}, iterations=3)
    assert np.abs(r.vertices - V).max() <= 1e-9
    assert np.abs(r.handle_rotations["top"] - np.eye(3)).max() <= 1e-9
    r2 = hd.solve({"top": Anchor(position=V[v] + [0.2, 0, 0], vertex=v)}, iterations=10)
    assert np.abs(r2.vertices[v] - (V[v] + [0.2, 0, 0])).max() <= 1e-12


def test_anchor_rigid_motion_commutes(rng):
    V, F, H = _bar()
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    t = rng.normal(size=3)
    goal = V[H["top"]].mean(0) + [0.3, 0.1, -0.1]
    r1 = deform_handles(V, F, H, {"top": Anchor(goal)}, "cotan", iterations=8, tol=0)
    r2 = deform_handles(V @ Q.T + t, F, H, {"top": Anchor(Q @ goal + t), "base": Rigid(center=[0, 0, 0])}, "cotan",
                        iterations=8, tol=0)
    assert np.abs(r2.vertices - (r1.vertices @ Q.T + t)).max() <= 1e-7
    assert np.abs(r2.handle_rotations["top"] - Q @ r1.handle_rotations["top"] @ Q.T).max() <= 1e-7


def test_handle_errors():
    V, F, H = _bar()
    with pytest.raises(UsageError, match="disjoint"):
        HandleDeformer(V, F, {"a": [0, 1], "b": [1, 2]})
    with pytest.raises(UsageError, match="non-empty"):
        HandleDeformer(V, F, {})
    hd = HandleDeformer(V, F, H)
    with pytest.raises(UsageError, match="unknown handle 'hand'"):
        hd.solve({"hand": Rigid()})
    with pytest.raises(UsageError, match="proper rotation"):
        hd.solve({"top": Rigid(rotation=np.diag([1.0, 1, -1]))})
    with pytest.raises(UsageError, match="targets.top.vertex"):
        hd.solve({"top": Anchor([0, 0, 0], vertex=int(H["base"][0]))})
    with pytest.raises(UsageError, match="targets.top.position"):
        hd.solve({"top": Anchor([0, 0])})
    with pytest.raises(UsageError, match="Rigid or Anchor"):
        hd.solve({"top": (1, 2, 3)})
