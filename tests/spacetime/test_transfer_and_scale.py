"""Control mesh transfer (§3.2), many keyframes on one factorization, progress, chunking."""

import numpy as np

from meshseq.geometry import control_mesh, mean_value_coordinates
from meshseq.rotations.quaternion import quat_wxyz_to_matrix
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime.transfer import ControlMeshTransfer


def test_control_mesh_follows_a_rigid_motion_exactly(bar):
    V0 = bar.vertices[0]
    Vc, Fc = control_mesh(V0, bar.faces, target_faces=60)
    t = ControlMeshTransfer(V0, bar.faces, Vc, Fc, n_b=8)
    assert t.bind.shape == (Vc.shape[0], 8)
    # binding = the 8 largest mean value weights of each control vertex (column of W)
    W = mean_value_coordinates(V0, Vc, Fc)
    j = 3
    assert set(t.bind[j]) == set(np.argsort(-W[:, j])[:8])
    assert np.allclose(t.place(V0), Vc, atol=1e-12)
    R = quat_wxyz_to_matrix(np.array([0.8, 0.1, -0.5, 0.3]))
    moved = V0 @ R.T + [1.0, -2.0, 0.5]
    assert np.allclose(t.place(moved), Vc @ R.T + [1.0, -2.0, 0.5], atol=1e-10)


def test_control_mesh_follows_the_twist(bar):
    # the frame-0 weights applied to the transferred control mesh give back the twisted frame roughly:
    # the control mesh followed the deformation (it is only an initial guess, so "roughly" is enough)
    V0, Vt = bar.vertices[0], bar.vertices[-1]
    Vc, Fc = control_mesh(V0, bar.faces, target_faces=60)
    t = ControlMeshTransfer(V0, bar.faces, Vc, Fc)
    Vc_t = t.place(Vt)
    W = mean_value_coordinates(V0, Vc, Fc)
    diag = np.linalg.norm(V0.max(0) - V0.min(0))
    assert np.abs(W @ Vc_t - Vt).max() < 0.1 * diag


def test_every_frame_a_keyframe_shares_one_factorization(bar):
    ed = Editor(bar, {"bottom": bar.groups["bottom"], "top": bar.groups["top"]}, iterations=3, chunk_frames=5)
    for f in range(bar.n_frames):
        ed.set_keyframe(f, {"top": HandleTarget(translate=[0.02 * f, 0.0, 0.0])})
    calls = []
    res = ed.propagate(progress=lambda n, total=None: calls.append((n, total)))
    assert res.report["counts"]["factorizations"] == 1
    assert res.report["counts"]["frames_solved"] == 0  # every frame is a keyframe
    top = bar.groups["top"]
    for f in range(bar.n_frames):
        d = res.sequence.vertices[f, top].mean(0) - bar.vertices[f, top].mean(0)
        assert np.allclose(d, [0.02 * f, 0, 0], atol=1e-9)
    assert calls[0] == (0, 0)


def test_chunking_does_not_change_the_result(bar):
    outs = []
    for chunk in (1, 4, 64):
        ed = Editor(bar, {"bottom": bar.groups["bottom"], "top": bar.groups["top"]}, iterations=3,
                    chunk_frames=chunk, keyframe_init="linear")
        ed.set_keyframe(3, {"top": HandleTarget(translate=[0.3, 0, 0])})
        calls = []
        outs.append(ed.propagate(progress=lambda n, total=None: calls.append(n)).sequence.vertices)
        assert sum(calls) == bar.n_frames - 1
    assert np.allclose(outs[0], outs[1], atol=1e-10) and np.allclose(outs[0], outs[2], atol=1e-10)
