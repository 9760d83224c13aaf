"""Fig. 4 on the built-in walker: a foot edited at two keyframes keeps the leg's edge lengths between
them; the local-translation baseline shrinks them."""

import numpy as np
import pytest

from meshseq.datasets import walker
from meshseq.geometry import edges
from meshseq.spacetime import Editor, HandleTarget


def rot(deg, axis):
    th = np.deg2rad(deg)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


@pytest.fixture(scope="module")
def walk():
    return walker(frames=16, resolution=0.5)


def leg_edges(seq, radius=0.35):
    V0 = seq.vertices[0]
    c = V0[seq.groups["foot_fl"]].mean(0)
    leg = np.flatnonzero(np.linalg.norm(V0 - c, axis=1) < radius)
    E = edges(seq.faces)
    return E[np.isin(E[:, 0], leg) & np.isin(E[:, 1], leg)]


def run(seq, propagation):
    h = {k: seq.groups[k] for k in ("foot_fl", "foot_fr", "foot_hl", "foot_hr", "body")}
    ed = Editor(seq, h, propagation=propagation, iterations=6, keyframe_init="linear")
    ed.set_keyframe(3, {"foot_fl": HandleTarget(translate=[0.0, 0.2, 0.0], rotation=rot(50, [0, 0, 1]))})
    ed.set_keyframe(11, {"foot_fl": HandleTarget(translate=[0.0, 0.2, 0.0], rotation=rot(-50, [0, 0, 1]))})
    return ed.propagate().sequence.vertices


def length_change(seq, out, E, t):
    L = lambda X: np.linalg.norm(X[E[:, 1]] - X[E[:, 0]], axis=1)
    return L(out[t]) / L(seq.vertices[t]) - 1.0


def test_leg_keeps_edge_lengths_where_local_translation_shrinks_them(walk):
    E = leg_edges(walk)
    ours = run(walk, "rotations")
    base = run(walk, "local_translation")
    mid = 7
    ch_ours = length_change(walk, ours, E, mid)
    ch_base = length_change(walk, base, E, mid)
    assert np.mean(np.abs(ch_ours)) < 0.5 * np.mean(np.abs(ch_base))
    # the foot itself: rigid in ours, shrunk by the baseline (averaged +-50 degree displacements)
    F = edges(walk.faces)
    foot = walk.groups["foot_fl"]
    Ef = F[np.isin(F[:, 0], foot) & np.isin(F[:, 1], foot)]
    assert np.abs(length_change(walk, ours, Ef, mid)).max() < 1e-6
    assert np.mean(length_change(walk, base, Ef, mid)) < -0.05
