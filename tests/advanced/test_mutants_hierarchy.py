"""The filter's handle hierarchy (paper §4.4: each handle is filtered relative to its parent) against
rigid-body kinematics written out.

A child handle rigidly attached to a parent that swings (turns about z while moving) has a constant
trajectory in its parent's frame, and any linear filter leaves a constant alone: after filtering, the
child must still sit at the same offset in the filtered parent's frame, with the same relative rotation.
Taken relative to the root instead (a hierarchy that ignores ``parents``), the child's world path is an
arc that the filter exaggerates on its own, and the offset from the parent changes by a large fraction
of its length.  A translation or a twist about one axis cannot tell the two apart; the turning parent
with an offset child can.
"""

import numpy as np

from meshseq.modes.filtering.filter import filter_trajectories, to_parent_frames, to_world

T = 60
OFFSET = np.array([1.0, 0.5, -0.25])  # the child in its parent's frame
REL = None  # relative rotation, set below


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def swinging_chain():
    t = np.arange(T)
    ang = 0.8 * np.sin(2 * np.pi * t / 12)
    pR = np.stack([rot_z(a) for a in ang])
    pc = np.stack([0.5 * np.sin(2 * np.pi * t / 13), 0.1 * t / T, np.zeros(T)], axis=1)
    rel = rot_x(0.4)
    cc = pc + np.einsum("tij,j->ti", pR, OFFSET)
    cR = np.einsum("tij,jk->tik", pR, rel)
    root = (np.zeros((T, 3)), np.broadcast_to(np.eye(3), (T, 3, 3)).copy())
    return {"parent": (pc, pR), "child": (cc, cR)}, root, rel


def test_parent_frames_of_a_rigidly_attached_child_are_its_offset():
    traj, root, rel = swinging_chain()
    parents = {"child": "parent"}
    local = to_parent_frames(traj, root, parents, ["parent", "child"])
    np.testing.assert_allclose(local["child"][0], np.broadcast_to(OFFSET, (T, 3)), atol=1e-12)
    np.testing.assert_allclose(local["child"][1], np.broadcast_to(rel, (T, 3, 3)), atol=1e-12)
    # the root is the world frame here: the parent's local trajectory is its world one
    np.testing.assert_allclose(local["parent"][0], traj["parent"][0], atol=1e-12)
    back = to_world(local, root, parents, ["parent", "child"])
    for n in traj:
        np.testing.assert_allclose(back[n][0], traj[n][0], atol=1e-12)
        np.testing.assert_allclose(back[n][1], traj[n][1], atol=1e-12)


def test_to_world_composes_through_the_parent():
    """``to_world`` of a constant local offset under a turning parent is ``c_p + R_p @ offset``."""
    traj, root, rel = swinging_chain()
    pc, pR = traj["parent"]
    local = {"parent": (pc, pR), "child": (np.broadcast_to(OFFSET, (T, 3)).copy(),
                                           np.broadcast_to(rel, (T, 3, 3)).copy())}
    out = to_world(local, root, {"child": "parent"}, ["parent", "child"])
    np.testing.assert_allclose(out["child"][0], traj["child"][0], atol=1e-12)
    np.testing.assert_allclose(out["child"][1], traj["child"][1], atol=1e-12)


def test_a_rigidly_attached_child_stays_attached_to_its_filtered_parent():
    traj, root, rel = swinging_chain()
    out = filter_trajectories(traj, root, {"child": "parent"}, kind="cartoon", sigma=3.0, strength=2.0)
    pc, pR = out["parent"]
    cc, cR = out["child"]
    # the filter did something to the parent (else the check below is empty)
    assert np.abs(pc - traj["parent"][0]).max() > 0.05
    offset = np.einsum("tji,tj->ti", pR, cc - pc)
    np.testing.assert_allclose(offset, np.broadcast_to(OFFSET, (T, 3)), atol=1e-9)
    np.testing.assert_allclose(np.einsum("tji,tjk->tik", pR, cR), np.broadcast_to(rel, (T, 3, 3)), atol=1e-9)


def test_without_the_parent_the_offset_would_change():
    """The same chain with no hierarchy: the child is filtered on its own and drifts from the parent
    (what the test above rules out), by 10 % of the offset's length (measured)."""
    traj, root, rel = swinging_chain()
    out = filter_trajectories(traj, root, {}, kind="cartoon", sigma=3.0, strength=2.0)
    pc, pR = out["parent"]
    offset = np.einsum("tji,tj->ti", pR, out["child"][0] - pc)
    assert np.abs(offset - OFFSET).max() > 0.05 * np.linalg.norm(OFFSET)  # measured 0.10
