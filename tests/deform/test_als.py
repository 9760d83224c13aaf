"""ALS deformer: exact cases, invariants over the mesh catalog, constraints, errors."""

import numpy as np
import pytest

from meshhelpers import catalog, cylinder, grid, twist_ends, with_degenerate
from meshseq.deform import ArapSystem, Deformer, deform
from meshseq.errors import ConstraintError, FormatError, UsageError

IDENTITY_TOL = 1e-9
RIGID_TOL = 1e-7
MONO_RTOL = 1e-10
CAT = catalog()


@pytest.mark.parametrize("name", sorted(CAT))
@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_identity_edit_gives_rest(name, weights):
    V, F = CAT[name]
    ids, _ = twist_ends(V, F)
    d = Deformer(V, F, ids, weights)
    r = d.solve(V[ids], iterations=3)
    assert np.abs(r.vertices - V).max() <= IDENTITY_TOL
    assert np.abs(r.rotations - np.eye(3)).max() <= 1e-6
    assert r.energies[-1] <= 1e-12


@pytest.mark.parametrize("name", sorted(CAT))
@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_energy_non_increasing_and_constraints_exact(name, weights):
    V, F = CAT[name]
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, weights)
    r = d.solve(tg, iterations=15, tol=0)
    e = np.asarray(r.energies)
    assert len(e) == 15 and np.all(np.isfinite(e))
    assert np.all(np.diff(e) <= MONO_RTOL * e[0])
    assert np.array_equal(r.vertices[ids], tg)
    assert np.all(np.isfinite(r.vertices))
    assert r.energies[-1] == pytest.approx(d.energy(r.vertices), rel=1e-12)
    assert np.abs(np.linalg.det(r.rotations) - 1).max() <= 1e-9


@pytest.mark.parametrize("name", sorted(CAT))
@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_rigid_motion_commutes(name, weights, rng):
    V, F = CAT[name]
    ids, tg = twist_ends(V, F)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    t = rng.normal(size=3)
    r1 = Deformer(V, F, ids, weights).solve(tg, iterations=8, tol=0)
    r2 = Deformer(V @ Q.T + t, F, ids, weights).solve(tg @ Q.T + t, iterations=8, tol=0)
    assert np.abs(r2.vertices - (r1.vertices @ Q.T + t)).max() <= RIGID_TOL
    assert np.abs(r2.rotations - Q @ r1.rotations @ Q.T).max() <= 1e-6


def test_translation_of_all_constraints_translates():
    V, F = grid()
    ids = np.arange(len(V))[::3]
    r = Deformer(V, F, ids).solve(V[ids] + [1.0, 2.0, 3.0], iterations=3, init="linear")
    assert np.abs(r.vertices - (V + [1.0, 2.0, 3.0])).max() <= IDENTITY_TOL


def test_degenerate_faces_finite():
    V, F = with_degenerate(*cylinder())
    ids, tg = twist_ends(V, F)
    for w in ("uniform", "cotan"):
        r = Deformer(V, F, ids, w).solve(tg, iterations=10)
        assert np.all(np.isfinite(r.vertices)) and np.all(np.isfinite(r.energies))


@pytest.mark.parametrize("build", ["Deformer", "ArapSystem", "HandleDeformer"])
def test_unconstrained_component_is_an_error(build):
    from meshseq.deform import HandleDeformer

    V1, F1 = cylinder()
    V2, F2 = grid()
    V = np.vstack([V1, V2 + 5.0])
    F = np.vstack([F1, F2 + len(V1)])
    make = {"Deformer": lambda: Deformer(V, F, [0, 1, 2]), "ArapSystem": lambda: ArapSystem(V, F, [0, 1, 2]),
            "HandleDeformer": lambda: HandleDeformer(V, F, {"a": [0, 1, 2]})}[build]
    with pytest.raises(ConstraintError, match=r"^constrained: connected component 1 \(40 vertices, e\.g\. vertex 122\)"
                                              r" holds no constrained vertex"):
        make()


def test_isolated_vertex_is_anchored():
    V, F = cylinder()
    V = np.vstack([V, [[3.0, 3, 3]]])
    ids, tg = twist_ends(V[:-1], F)
    d = Deformer(V, F, ids)
    assert d.system.auto_anchored.tolist() == [len(V) - 1]
    r = d.solve(tg)
    assert np.array_equal(r.vertices[-1], V[-1])


def test_bad_inputs():
    V, F = cylinder()
    with pytest.raises(UsageError, match="constrained"):
        Deformer(V, F, [0, len(V)])
    with pytest.raises(UsageError, match="twice"):
        Deformer(V, F, [0, 0])
    with pytest.raises(UsageError, match="weights"):
        Deformer(V, F, [0], "mean")
    with pytest.raises(FormatError):
        Deformer(V[:, :2], F, [0])
    d = Deformer(V, F, [0, 1])
    with pytest.raises(UsageError, match=r"targets: expected shape \(2, 3\)"):
        d.solve(np.zeros((3, 3)))
    with pytest.raises(UsageError, match="init"):
        d.solve(V[[0, 1]], init="nope")
    with pytest.raises(UsageError, match="init"):
        d.solve(V[[0, 1]], init=np.zeros((3, 3)))
    with pytest.raises(UsageError, match="method"):
        d.solve(V[[0, 1]], method="magic")


def test_warm_start_continues():
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, "cotan")
    r10 = d.solve(tg, iterations=10, tol=0)
    r5 = d.solve(tg, iterations=5, tol=0)
    r55 = d.solve(tg, iterations=5, tol=0, init=r5.vertices)
    assert np.abs(r55.vertices - r10.vertices).max() <= 1e-9


def test_tolerance_stops_early():
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    r = Deformer(V, F, ids).solve(tg, iterations=500, tol=1e-3)
    assert r.converged and r.iterations < 500 and len(r.energies) == r.iterations


def test_numba_and_numpy_give_same_result(monkeypatch):
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    r1 = Deformer(V, F, ids, "cotan").solve(tg, iterations=6, tol=0)
    monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    r2 = Deformer(V, F, ids, "cotan").solve(tg, iterations=6, tol=0)
    assert np.abs(r1.vertices - r2.vertices).max() <= 1e-9
    assert np.allclose(r1.energies, r2.energies, rtol=1e-9)


def test_soft_constraints_pull():
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    mid = [int(np.argmin(np.abs(V[:, 2] - 0.5)))]
    d0 = Deformer(V, F, ids)
    free = d0.solve(tg).vertices[mid]
    goal = V[mid] + [0.0, 0.0, 0.2]
    d = Deformer(V, F, ids, soft=mid, soft_weights=1e3)
    r = d.solve(tg, soft_targets=goal, tol=0)
    assert np.linalg.norm(r.vertices[mid] - goal) < 0.2 * np.linalg.norm(free - goal)
    assert np.all(np.diff(r.energies) <= MONO_RTOL * r.energies[0])


def test_batched_system_matches_single(rng):
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    sys_ = ArapSystem(V, F, ids, "uniform")
    R = np.stack([sys_.fit(V + 0.01 * rng.normal(size=V.shape)) for _ in range(3)])
    Vr = np.stack([V * (1 + 0.1 * t) for t in range(3)])
    B = sys_.rhs(R, Vr)
    C = np.stack([tg + t for t in range(3)])
    U = sys_.solve(B, C)
    for t in range(3):
        Ut = sys_.solve(sys_.rhs(R[t], Vr[t]), C[t])
        assert np.abs(U[t] - Ut).max() <= 1e-12


@pytest.mark.parametrize("method", ["linear", "two_pass"])
def test_baselines(method):
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, "cotan")
    r = d.solve(tg, method=method)
    assert np.array_equal(r.vertices[ids], tg)
    als = d.solve(tg, iterations=30)
    assert als.energies[-1] <= r.energies[0]
    rid = d.solve(V[ids], method=method)
    assert np.abs(rid.vertices - V).max() <= IDENTITY_TOL


def test_two_pass_follows_handle_rotation():
    # a pure rigid rotation of the whole constrained set: two-pass reproduces it exactly, linear does not
    V, F = cylinder()
    ids, _ = twist_ends(V, F)
    th = 0.8
    Rz = np.array([[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]])
    d = Deformer(V, F, ids, "cotan")
    tg = V[ids] @ Rz.T
    tp = d.solve(tg, method="two_pass").vertices
    lin = d.solve(tg, method="linear").vertices
    assert np.abs(tp - V @ Rz.T).max() <= 1e-8
    assert np.abs(lin - V @ Rz.T).max() > 1e-3


def test_one_call():
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    r = deform(V, F, ids, tg, weights="cotan", iterations=4)
    assert r.vertices.shape == V.shape and r.iterations <= 4
    # the one-call function is the object's solve, not a variant of it
    ref = Deformer(V, F, ids, "cotan").solve(tg, iterations=4)
    assert np.array_equal(r.vertices, ref.vertices) and r.energies == ref.energies
    assert np.array_equal(r.vertices[ids], tg)
