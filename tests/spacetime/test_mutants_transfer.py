"""Control-mesh transfer (paper §3.2) against its definition, written out with the geometry building blocks.

Each control vertex is bound to the ``n_b`` fine vertices with its largest mean value coordinates, stored in
their local frames at frame 0, and placed at another frame as the mean of ``v_i + Fr_i x_i`` over them.  A
rigid motion cannot tell one bound vertex from the mean of all of them (each gives the exact placement), so
the check is made on a twisting bar, where they differ.
"""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.geometry import local_frames, mean_value_coordinates
from meshseq.spacetime.transfer import ControlMeshTransfer


def box(lo, hi):
    """A closed triangulated box (outward normals) from corner ``lo`` to ``hi``."""
    x = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    V = lo + x * (hi - lo)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int64)
    return V, F


@pytest.fixture(scope="module")
def twisting():
    return twist_bar(frames=6, angle=90.0, cross_divisions=3, length_divisions=8)


@pytest.mark.parametrize("n_b", [1, 4, 8])
def test_placed_control_vertices_are_the_mean_over_their_bound_vertices(twisting, n_b):
    Vs, F = twisting.vertices, twisting.faces
    V0 = Vs[0]
    pad = 0.2 * np.ptp(V0, axis=0)
    Vc, Fc = box(V0.min(0) - pad, V0.max(0) + pad)
    W = mean_value_coordinates(V0, Vc, Fc)
    W = W.toarray() if hasattr(W, "toarray") else np.asarray(W)
    tr = ControlMeshTransfer(V0, F, Vc, Fc, n_b=n_b)
    Fr0 = local_frames(V0, F)
    for t in (0, 3, 5):
        Fr = local_frames(Vs[t], F)
        got = tr.place(Vs[t])
        for c in range(len(Vc)):
            bound = np.argsort(-W[:, c], kind="stable")[:n_b]
            x = np.einsum("mab,ma->mb", Fr0[bound], Vc[c] - V0[bound])  # Fr^T (v~ - v) at frame 0
            want = np.mean(Vs[t][bound] + np.einsum("mab,mb->ma", Fr[bound], x), axis=0)
            assert np.abs(got[c] - want).max() <= 1e-9, (t, c)
    assert np.abs(tr.place(V0) - Vc).max() <= 1e-9  # frame 0 gives the control mesh back
    if n_b == 8:  # the documented default (the Editor relies on it)
        assert np.abs(ControlMeshTransfer(V0, F, Vc, Fc).place(Vs[5]) - tr.place(Vs[5])).max() == 0.0
    if n_b > 1:  # the twist moves the box's corners differently through different bound vertices
        one = ControlMeshTransfer(V0, F, Vc, Fc, n_b=1).place(Vs[5])
        assert np.abs(one - tr.place(Vs[5])).max() > 1e-3
