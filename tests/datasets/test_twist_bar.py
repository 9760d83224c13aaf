"""The twisting box bar (paper Fig. 3)."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.datasets import twist_bar
from meshseq.datasets.twist_bar import box_surface

from topohelpers import closed_manifold_problems, signed_volumes

#: twist angles are analytic; positions agree to float64 rounding
EXACT = 1e-12


def test_unit_cube_is_twelve_outward_triangles():
    V, F = box_surface(1, 1, 1)
    assert V.shape == (8, 3) and F.shape == (12, 3)
    assert closed_manifold_problems(F, 8) == []
    assert signed_volumes(V[None], F)[0] == pytest.approx(1.0)


def test_default_size_is_the_papers_box():
    seq = twist_bar()
    assert seq.n_faces == 1664
    assert seq.n_frames == 20
    assert seq.n_vertices == 834


def test_closed_one_component_outward_in_every_frame():
    seq = twist_bar()
    assert closed_manifold_problems(seq.faces, seq.n_vertices) == []
    vol = signed_volumes(seq.vertices, seq.faces)
    assert np.all(vol > 0)
    assert vol[0] == pytest.approx(1.0 * 1.0 * 2.75)


def test_deterministic():
    a, b = twist_bar(), twist_bar()
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    for k in a.groups:
        assert np.array_equal(a.groups[k], b.groups[k])


def test_twist_is_progressive_and_proportional_to_height():
    seq = twist_bar(angle=180.0)
    Vs = seq.vertices
    top, bottom, mid = seq.groups["top"], seq.groups["bottom"], seq.groups["middle"]
    # bottom cap never moves, heights never change
    assert np.abs(Vs[:, bottom] - Vs[0, bottom]).max() < EXACT
    assert np.abs(Vs[:, :, 1] - Vs[0, :, 1]).max() == 0
    # the top has turned 180 degrees at the end: x, z negated
    assert np.allclose(Vs[-1, top][:, [0, 2]], -Vs[0, top][:, [0, 2]], atol=EXACT)

    def turn(t, ids):
        a0 = np.arctan2(Vs[0, ids, 0], Vs[0, ids, 2])
        a1 = np.arctan2(Vs[t, ids, 0], Vs[t, ids, 2])
        return np.rad2deg(np.angle(np.exp(1j * (a1 - a0))).mean())

    h = Vs[0, mid[0], 1] / 2.75
    assert turn(19, mid) == pytest.approx(180.0 * h, abs=1e-6)
    angles = [turn(t, top) for t in range(0, 20, 3)]
    assert np.all(np.diff(angles) > 0)


def test_frame_zero_is_the_rest_box():
    seq = twist_bar()
    V = seq.vertices[0]
    assert np.allclose(V.min(0), [-0.5, 0, -0.5]) and np.allclose(V.max(0), [0.5, 2.75, 0.5])


def test_parameters():
    seq = twist_bar(frames=1, cross_divisions=2, length_divisions=5, width=2.0, length=1.0)
    assert seq.n_frames == 1 and seq.n_faces == 4 * 4 + 8 * 2 * 5
    assert closed_manifold_problems(seq.faces, seq.n_vertices) == []
