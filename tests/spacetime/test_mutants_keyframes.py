"""Keyframe solves (paper §3 step 2, the ALS of §2) against libigl's ARAP, a test-only peer.

A bar's top handle is bent and turned at a keyframe; the Editor's keyframe and libigl's ARAP (spokes energy,
the eq. (2) energy with cotan weights) get the same constrained vertices, the same targets and the same
linear start.  With cotan weights both minimize the same energy, so they must reach the same shape; with
uniform weights the keyframe must match the static Deformer of meshseq.deform (a second ALS, written apart
from the batched one of spacetime/keyframes).  Skipping the global step, the local step (rotation fit) or
the ALS loop leaves the keyframe at (or near) the linear start, whose energy is 2-3x higher.
"""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.deform import Deformer
from meshseq.sequence import MeshSequence
from meshseq.spacetime import Editor, HandleTarget

igl = pytest.importorskip("igl")

#: the two ALS implementations agree to this energy ratio after 10 iterations (measured 1e-6)
PEER_RTOL = 1e-3
#: and to this distance relative to the bar's length (measured 1e-5 with cotan weights)
PEER_ATOL = 1e-3


@pytest.fixture(scope="module")
def bent():
    b = twist_bar(frames=2, angle=0.0, cross_divisions=4, length_divisions=11)
    seq = MeshSequence(b.vertices[:1], b.faces, groups=b.groups)
    h = {"bottom": b.groups["bottom"], "top": b.groups["top"]}
    V0 = seq.vertices[0]
    a = np.deg2rad(60.0)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    target = HandleTarget(position=V0[h["top"]].mean(0) + [-0.8, -0.4, 0.0], rotation=Rz)
    return seq, h, target


def keyframe(bent, weights):
    """The Editor's keyframe, its rest frame, the constrained vertices and a static Deformer on them."""
    seq, h, target = bent
    ed = Editor(seq, h, weights=weights, iterations=10)
    ed.set_keyframe(0, {"top": target})
    U = ed.propagate().sequence.vertices[0]
    V0 = seq.vertices[0]
    ids = np.r_[h["bottom"], h["top"]]
    return U, V0, ids, Deformer(V0, seq.faces, ids, weights)


def test_cotan_keyframe_reaches_the_libigl_arap_minimum(bent):
    U, V0, ids, d = keyframe(bent, "cotan")
    start = d.linear(U[ids])
    data = igl.ARAPData()
    data.energy = igl.ARAP_ENERGY_TYPE_SPOKES
    data.max_iter = 10
    igl.arap_precomputation(V0, bent[0].faces, 3, ids.astype(np.int32), data)
    theirs = igl.arap_solve(U[ids], data, start.copy())
    length = np.ptp(V0[:, 1])
    assert d.energy(U) <= (1 + PEER_RTOL) * d.energy(theirs)
    assert np.abs(U - theirs).max() <= PEER_ATOL * length
    # the ALS did work: the linear start is far worse
    assert d.energy(start) > 2.0 * d.energy(U)


def test_uniform_keyframe_equals_the_static_deformer(bent):
    U, V0, ids, d = keyframe(bent, "uniform")
    own = d.solve(U[ids], iterations=10, init="linear", tol=0).vertices
    assert d.energy(U) <= (1 + PEER_RTOL) * d.energy(own)
    assert np.abs(U - own).max() <= PEER_ATOL * np.ptp(V0[:, 1])
    assert d.energy(d.linear(U[ids])) > 2.0 * d.energy(U)
