"""Mean value coordinates, winding numbers and automatic control meshes."""

import numpy as np
import pytest

from meshhelpers import data_path, cylinder, icosphere
from meshseq.geometry import box_mesh, close_holes, control_mesh, mean_value_coordinates, signed_volume, winding_numbers

AFFINE_TOL = 1e-9


def test_mvc_affine_reproduction_inside_outside_on(rng):
    Vc, Fc = icosphere(1)
    P = rng.normal(size=(600, 3))
    P *= (rng.uniform(0, 1.6, size=600) / np.linalg.norm(P, axis=1))[:, None]
    on_face = Vc[Fc[:5]].mean(axis=1)
    P = np.vstack([P, Vc[:4], on_face])
    W = mean_value_coordinates(P, Vc, Fc)
    assert np.all(np.isfinite(W))
    assert np.abs(W.sum(1) - 1).max() <= AFFINE_TOL
    assert np.abs(W @ Vc - P).max() <= 1e-8
    inside = winding_numbers(P, Vc, Fc) > 0.5
    assert np.all(W[inside & (np.linalg.norm(P, axis=1) < 0.8)] >= -1e-12)  # convex cage: positive
    assert np.array_equal(W[600:604], np.eye(len(Vc))[:4])
    f0 = W[604]
    assert np.allclose(f0[Fc[0]], 1 / 3) and abs(f0.sum() - f0[Fc[0]].sum()) <= 1e-12


def test_winding_numbers_box():
    Vb, Fb = box_mesh([0, 0, 0], [1, 1, 1])
    assert signed_volume(Vb, Fb) == pytest.approx(1.0)
    w = winding_numbers(np.array([[0.5, 0.5, 0.5], [2, 0.5, 0.5], [0.1, 0.9, 0.2]]), Vb, Fb)
    assert np.allclose(w, [1, 0, 1])


def test_close_holes_makes_closed():
    V, F = cylinder(capped=False)
    V2, F2 = close_holes(V, F)
    assert len(V2) == len(V) + 2
    from meshseq.sequence import boundary_loops

    assert boundary_loops(F2) == 0
    assert signed_volume(V2, F2) > 0


def test_control_mesh_encloses_open_mesh():
    V, F = cylinder(nu=24, nv=20, capped=False)
    Vc, Fc = control_mesh(V, F, target_faces=60)
    assert len(Fc) <= 80
    assert np.all(winding_numbers(V, Vc, Fc) > 0.5)
    W = mean_value_coordinates(V, Vc, Fc)
    assert np.abs(W @ Vc - V).max() <= AFFINE_TOL


@pytest.mark.realdata
@pytest.mark.slow
def test_control_mesh_bunny():
    from meshseq import io as mio

    seq = mio.load(data_path("static", "bunny.off"))
    V, F = seq.vertices[0], seq.faces
    Vc, Fc = control_mesh(V, F, target_faces=300)
    assert len(Fc) <= 320
    assert np.all(winding_numbers(V, Vc, Fc) > 0.5)


def test_numba_and_numpy_mvc_agree(rng, monkeypatch):
    Vc, Fc = icosphere(1)
    P = rng.uniform(-1.2, 1.2, size=(400, 3))
    P = np.vstack([P, Vc[:2], Vc[Fc[:2]].mean(axis=1)])
    W1 = mean_value_coordinates(P, Vc, Fc)
    w1 = winding_numbers(P, Vc, Fc)
    monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    W2 = mean_value_coordinates(P, Vc, Fc)
    w2 = winding_numbers(P, Vc, Fc)
    assert np.abs(W1 - W2).max() <= 1e-10
    assert np.abs(w1 - w2).max() <= 1e-12
