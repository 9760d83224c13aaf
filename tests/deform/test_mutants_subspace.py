"""The subspace solver (paper §2 after Huang et al. 2006) against its reduced problem written out densely.

With the fine positions tied to the cage by ``U = W Vc``, one subspace step from identity rotations solves
the normal equations ``(W^T L W + lambda/2 W_c^T W_c) Vc = W^T b + lambda/2 W_c^T T`` of the docstring,
built here with dense numpy from the Laplacian and the mean value coordinates, and snaps the constrained
rows.  The rest shape and a translation are reproduced exactly (affine reproduction of the mean value
coordinates), and the penalty is ``lambda = 2 * PENALTY * tr(W^T L W) / tr(W_c^T W_c)``.
"""

import numpy as np
import pytest

from meshseq.core.errors import UsageError
from meshseq.deform import Deformer
from meshseq.deform.subspace import PENALTY, SubspaceSolver, control_arrays
from meshseq.geometry import box_mesh

V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]) * [1.0, 1.3, 0.8]
F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
CAGE = box_mesh(np.array([-1.5, -1.8, -1.2]), np.array([1.4, 1.6, 1.3]))
IDS = [0, 4]


@pytest.fixture(scope="module")
def solver():
    d = Deformer(V, F, IDS, "uniform", control_mesh=CAGE)
    d.subspace(V[IDS])
    return d, d._subspace


def test_penalty_weight_is_the_documented_ratio(solver):
    d, s = solver
    L = d.system.L.toarray()
    W = s.W
    np.testing.assert_allclose(W @ s.Vc, V, atol=1e-9)  # mean value coordinates reproduce the rest shape
    tA = np.trace(W.T @ L @ W)
    tC = np.sum(W[IDS] ** 2)
    assert s.lam == pytest.approx(2.0 * PENALTY * tA / tC, rel=1e-12)


def test_one_step_is_the_reduced_least_squares_solution(solver):
    d, s = solver
    T = V[IDS] + [[0.3, 0.0, 0.1], [0.0, 0.2, -0.2]]
    U, R = s.solve(T, iterations=1)
    # the reduced normal equations (W^T L W + lam/2 Wc^T Wc) Vc = W^T b + lam/2 Wc^T T, b from R = I
    L = d.system.L.toarray()
    W = s.W
    b = d.system.rhs(np.broadcast_to(np.eye(3), (6, 3, 3)).copy())
    M = W.T @ L @ W + 0.5 * s.lam * W[IDS].T @ W[IDS]
    Vc = np.linalg.solve(M, W.T @ b + 0.5 * s.lam * W[IDS].T @ T)
    want = W @ Vc
    want[IDS] = T  # snapped to the targets
    np.testing.assert_allclose(U, want, atol=1e-8)
    np.testing.assert_allclose(R, d.system.fit(U), atol=1e-12)
    np.testing.assert_array_equal(U[IDS], T)
    # at least one iteration is run even when 0 is asked for
    np.testing.assert_allclose(s.solve(T, iterations=0)[0], U, atol=1e-12)


def test_a_translation_is_reproduced_exactly(solver):
    d, s = solver
    t = np.array([0.4, -1.0, 2.0])
    U, R = s.solve(V[IDS] + t, iterations=3)
    np.testing.assert_allclose(U, V + t, atol=1e-9)
    np.testing.assert_allclose(R, np.broadcast_to(np.eye(3), (6, 3, 3)), atol=1e-9)


def test_energy_terms(solver):
    d, s = solver
    T = V[IDS] + 0.1
    U = V + 0.05
    e, pen = s.energy_terms(U, T)
    assert e == pytest.approx(d.energy(U))
    assert pen == pytest.approx(0.5 * s.lam * np.sum((U[IDS] - T) ** 2))


def test_control_arrays():
    assert control_arrays(None) is None
    Vc, Fc = control_arrays((CAGE[0].tolist(), CAGE[1].tolist()))
    assert Vc.dtype == np.float64 and Fc.dtype == np.int64 and Vc.shape == CAGE[0].shape
    with pytest.raises(UsageError) as e:
        control_arrays("cage.obj")
    assert str(e.value) == ("control_mesh: expected a (Vc, Fc) pair of arrays, got the path 'cage.obj'; read it with "
                            "meshseq.io.read_control_mesh (the Editor and the spec take paths)")
    with pytest.raises(UsageError) as e:
        control_arrays(42)
    assert str(e.value) == "control_mesh: expected a path or a (Vc, Fc) pair, got int"
    with pytest.raises(UsageError) as e:
        control_arrays((1, 2, 3))
    assert str(e.value) == "control_mesh: expected a path or a (Vc, Fc) pair, got tuple"


def test_a_cage_vertex_no_fine_vertex_uses_still_factors():
    # a cage with an extra far vertex (in no face: weight 0 everywhere): the ridge keeps M positive definite
    Vc = np.vstack([CAGE[0], [[50.0, 50, 50]]])
    d = Deformer(V, F, IDS, "uniform", control_mesh=(Vc, CAGE[1]))
    U, _ = d.subspace(V[IDS] + [0.0, 0.0, 0.5])
    np.testing.assert_allclose(U, V + [0, 0, 0.5], atol=1e-6)
