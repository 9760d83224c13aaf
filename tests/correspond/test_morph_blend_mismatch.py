"""The morph's blend of Laplacian coordinates (``blend_frame``): turns are interpolated, mismatches are not.

The target is the source turned rigidly about z.  For a turn the blended δ at t = ½ are the source's δ
turned halfway (δ of a rigid motion turn with it); past 120° -- where the local frames disagree the
way a folded patch of a map makes them -- they are the plain average of the two δ.  Both expected
values come from this file's own rotations, not from the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.modes.morphing.blend import ROTATION_BLEND_DEGREES, MorphSolver, blend_frame
from meshhelpers import icosphere


def _rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


@pytest.fixture(scope="module")
def mesh():
    V, F = icosphere(2)
    V = V * [1.0, 0.7, 0.5] + 0.05 * np.sin(7 * V)  # no symmetry to hide a wrong rotation
    return V, F, MorphSolver(V, F)


@pytest.mark.parametrize("deg", [20.0, 50.0])
def test_a_turn_is_interpolated(mesh, deg):
    V, F, s = mesh
    assert deg < ROTATION_BLEND_DEGREES[0]
    d, lin = blend_frame(s.L, F, s.rings, V, V @ _rot_z(deg).T, 0.5)
    expect = (s.L @ V) @ _rot_z(deg / 2).T
    assert np.abs(d - expect).max() < 1e-9 * np.abs(expect).max()
    assert np.allclose(lin, 0.5 * (V + V @ _rot_z(deg).T))


@pytest.mark.parametrize("deg", [130.0, 175.0])
def test_a_mismatch_blends_linearly(mesh, deg):
    V, F, s = mesh
    assert deg > ROTATION_BLEND_DEGREES[1]
    d, _ = blend_frame(s.L, F, s.rings, V, V @ _rot_z(deg).T, 0.5)
    expect = 0.5 * (s.L @ V + (s.L @ V) @ _rot_z(deg).T)
    assert np.abs(d - expect).max() < 1e-9 * np.abs(s.L @ V).max()


@pytest.mark.parametrize("deg", [20.0, 90.0, 175.0])
def test_the_ends_are_the_inputs(mesh, deg):
    V, F, s = mesh
    W = V @ _rot_z(deg).T
    for t, X in ((0.0, V), (1.0, W)):
        d, _ = blend_frame(s.L, F, s.rings, V, W, t)
        assert np.abs(d - s.L @ X).max() < 1e-9 * np.abs(s.L @ V).max()
