"""Geometry operators: exact tiny cases and invariants over a catalog of meshes."""

import numpy as np
import pytest

from meshhelpers import catalog, with_degenerate, cylinder
from meshseq.errors import UsageError
from meshseq.geometry import (adjacency_matrix, differential_coordinates, edge_weights, laplacian, local_coordinates,
                              local_frames, one_rings, vertex_normals, cotan_weights)

TOL = 1e-12
CAT = catalog()


def test_adjacency_tetra(tetra):
    V, F = tetra
    A = adjacency_matrix(F, 4).toarray()
    assert np.array_equal(A, np.ones((4, 4)) - np.eye(4))
    indptr, indices = one_rings(F, 4)
    assert indptr.tolist() == [0, 3, 6, 9, 12]
    assert indices[:3].tolist() == [1, 2, 3]


def test_cotan_two_triangles(two_triangles):
    V, F = two_triangles
    W = edge_weights(V, F, "cotan").toarray()
    # right isoceles triangles: the diagonal (0,2) sees two right angles -> 0 (floored), legs see 45 deg -> 1/2
    assert W[0, 1] == pytest.approx(0.5)
    assert W[0, 2] == pytest.approx(0.0, abs=1e-3)
    assert W[0, 2] > 0
    L = laplacian(V, F, "uniform").toarray()
    assert L[0, 0] == 3 and L[1, 1] == 2


@pytest.mark.parametrize("name", sorted(CAT))
@pytest.mark.parametrize("kind", ["uniform", "cotan"])
def test_laplacian_invariants(name, kind):
    V, F = CAT[name]
    W = edge_weights(V, F, kind)
    assert np.all(np.isfinite(W.data)) and np.all(W.data >= 0)
    assert abs(W - W.T).max() <= TOL
    L = laplacian(V, F, kind)
    assert np.abs(L @ np.ones(len(V))).max() <= 1e-9 * max(1.0, abs(L).max())
    ev = np.linalg.eigvalsh(L.toarray())
    assert ev.min() >= -1e-8 * ev.max()
    assert np.array_equal((W != 0).toarray(), adjacency_matrix(F, len(V)).toarray() != 0)


def test_cotan_degenerate_is_finite():
    V, F = with_degenerate(*cylinder())
    W = cotan_weights(V, F, clamp=False)
    assert np.all(np.isfinite(W.data))
    assert np.all(np.isfinite(differential_coordinates(V, F, "cotan")))


def test_unknown_weights():
    V, F = cylinder()
    with pytest.raises(UsageError, match="weights"):
        edge_weights(V, F, "mean")


@pytest.mark.parametrize("name", sorted(CAT))
def test_frames_orthonormal_and_rigid_invariant(name, rng):
    V, F = CAT[name]
    Fr = local_frames(V, F)
    assert np.abs(np.einsum("nji,njk->nik", Fr, Fr) - np.eye(3)).max() <= 1e-10
    assert np.abs(np.linalg.det(Fr) - 1).max() <= 1e-10
    N = vertex_normals(V, F)
    assert np.allclose(Fr[:, :, 2], N)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    V2 = V @ Q.T + rng.normal(size=3)
    _, _, c1 = local_coordinates(V, F)
    _, _, c2 = local_coordinates(V2, F)
    assert np.abs(c1 - c2).max() <= 1e-9


def test_sphere_normals_point_out():
    V, F = CAT["icosphere_closed"]
    N = vertex_normals(V, F)
    assert np.all(np.einsum("ij,ij->i", N, V) > 0.95)
