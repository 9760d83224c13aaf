"""Agreement with libigl's ARAP (a test-only peer): same constraints, same initial guess, 10 iterations,
both results evaluated with meshseq's eq. (2) energy (cotan weights)."""

import numpy as np
import pytest

from meshhelpers import data_path, cylinder, icosphere, twist_ends
from meshseq.deform import Deformer

igl = pytest.importorskip("igl")

PEER_RTOL = 0.01


def _igl(V, F, ids, tg, energy, iterations=10):
    data = igl.ARAPData()
    data.energy = energy
    data.max_iter = iterations
    igl.arap_precomputation(V, F, 3, ids.astype(np.int32), data)
    U0 = V.copy()
    U0[ids] = tg
    return igl.arap_solve(tg, data, U0)


@pytest.mark.parametrize("mesh", ["cylinder", "icosphere"])
def test_spokes_energy_matches_libigl(mesh):
    # well-shaped meshes (no negative cotangent weight, so clamping changes nothing)
    if mesh == "cylinder":
        V, F = cylinder(nu=20, nv=30, r=0.1)
    else:
        V, F = icosphere(3)
        V[:, 2] *= 2.0
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, "cotan")
    ours = d.solve(tg, iterations=10, tol=0).energies[-1]
    theirs = d.energy(_igl(V, F, ids, tg, igl.ARAP_ENERGY_TYPE_SPOKES))
    assert abs(ours - theirs) <= PEER_RTOL * theirs


@pytest.mark.realdata
def test_bunny_matches_libigl_default():
    # the bunny has obtuse pairs (negative raw cotangents), where libigl's raw-weight SPOKES solve
    # diverges; its default (spokes-and-rims) energy is compared instead
    from meshseq import io as mio

    seq = mio.load(data_path("static", "bunny.off"))
    V, F = seq.vertices[0], seq.faces
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, "cotan")
    ours = d.solve(tg, iterations=10, tol=0).energies[-1]
    theirs = d.energy(_igl(V, F, ids, tg, igl.ARAP_ENERGY_TYPE_DEFAULT))
    assert abs(ours - theirs) <= PEER_RTOL * theirs
