"""The §4 modes take their up axis from the sequence (``MeshSequence.up``) unless a section names one."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.advanced import apply

from bipedhelpers import make_biped

FEET2 = ["foot_l", "foot_r"]
#: a rotated input gives the rotated output to round-off (fraction of the diagonal)
EQUIVARIANCE_RTOL = 1e-9
#: +Y -> +Z: (x, y, z) -> (x, -z, y)
R_Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def _spec(points, up=None):
    sec = {"points": points.tolist(), "feet": FEET2}
    fp = {"handles": FEET2, "terrain": {"kind": "plane", "height": 0.05}}
    if up:
        sec["up"] = fp["up"] = up
    return {"version": 1, "handles": {n: {"group": n} for n in FEET2}, "path": sec, "footprints": fp}


@pytest.mark.slow
def test_path_and_terrain_on_a_z_up_sequence_are_the_y_up_edit_rotated():
    seq, _ = make_biped(frames=40)
    th = np.linspace(0, np.pi / 2, 9)
    P = np.c_[np.sin(th), np.zeros_like(th), 1 - np.cos(th)]  # 3-D points on the y = 0 ground
    out_y, _ = apply(seq, _spec(P))
    seq_z = seq.replace(vertices=seq.vertices @ R_Y_TO_Z.T, up="+Z")
    out_z, _ = apply(seq_z, _spec(P @ R_Y_TO_Z.T))
    d = seq.diagonal
    assert np.abs(out_y.vertices @ R_Y_TO_Z.T - out_z.vertices).max() < EQUIVARIANCE_RTOL * d
    # a section's own up wins over the sequence's
    out_given, _ = apply(seq_z.replace(up="+Y"), _spec(P @ R_Y_TO_Z.T, up="+Z"))
    np.testing.assert_array_equal(out_given.vertices, out_z.vertices)
    # and the wrong ground is far off (the test can fail)
    out_wrong, _ = apply(seq_z.replace(up="+Y"), _spec(P @ R_Y_TO_Z.T))
    assert np.abs(out_y.vertices @ R_Y_TO_Z.T - out_wrong.vertices).max() > 0.1 * d
