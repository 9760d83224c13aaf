"""The static ARAP building blocks (paper §2, eq. 2-3) against the energy written out edge by edge.

``ArapSystem``: its global step must be the dense least-squares minimizer of
``sum_i sum_j w_ij |(u_j - u_i) - R_i (v_j - v_i)|^2 + sum_k lambda_k |u_k - t_k|^2`` over the free
vertices (``numpy.linalg.lstsq`` with one row per directed edge and per soft term), its right-hand side
and covariances the sums of the docstrings, its energy the sum itself.  ``check_ids`` and the Deformer
name the argument and what was expected in every error; ``DeformResult`` reports what was run.
"""

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.core.errors import UsageError
from meshseq.deform import ArapSystem, Deformer
from meshseq.deform.system import TIE_BREAK, check_ids, tie_break

# an octahedron: 6 vertices, 12 faces, every vertex of degree 4
V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]) * [1.0, 1.3, 0.8]
F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])


def directed_edges(F):
    e = set()
    for f in F:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            e.add((int(a), int(b)))
            e.add((int(b), int(a)))
    return sorted(e)


def weight_of(sys_, i, j):
    return float(sys_.W[i, j])


def written_energy(sys_, U, R, Vr=V):
    return sum(weight_of(sys_, i, j) * np.sum(((U[j] - U[i]) - R[i] @ (Vr[j] - Vr[i])) ** 2)
               for i, j in directed_edges(F))


def dense_solve(sys_, R, C, soft=None, lam=None, St=None, Vr=V):
    """argmin over the free vertices of the written energy (+ soft terms), constrained rows at ``C``."""
    n = Vr.shape[0]
    free = [i for i in range(n) if i not in set(sys_.constrained.tolist())]
    col = {v: k for k, v in enumerate(free)}
    Ufix = np.zeros((n, 3))
    Ufix[sys_.constrained] = C
    rows, rhs = [], []
    for i, j in directed_edges(F):
        s = np.sqrt(weight_of(sys_, i, j))
        r = np.zeros(len(free))
        y = R[i] @ (Vr[j] - Vr[i])
        if j in col:
            r[col[j]] += s
        else:
            y = y - Ufix[j]
        if i in col:
            r[col[i]] -= s
        else:
            y = y + Ufix[i]
        rows.append(r)
        rhs.append(s * y)
    if soft is not None:
        for k, v in enumerate(soft):
            r = np.zeros(len(free))
            r[col[v]] = np.sqrt(lam[k])
            rows.append(r)
            rhs.append(np.sqrt(lam[k]) * St[k])
    X = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    U = Ufix.copy()
    U[free] = X
    return U


@pytest.fixture
def R():
    return Rotation.random(6, random_state=3).as_matrix()


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_global_step_is_the_least_squares_minimizer(weights, R):
    sys_ = ArapSystem(V, F, [0, 4], weights)
    C = V[[0, 4]] + [[0.2, 0.1, 0.0], [0.0, -0.3, 0.4]]
    U = sys_.solve(sys_.rhs(R), C)
    np.testing.assert_allclose(U, dense_solve(sys_, R, C), atol=1e-10)
    np.testing.assert_array_equal(U[[0, 4]], C)
    # many frames at once: each is its own minimizer
    R2 = Rotation.random(6, random_state=4).as_matrix()
    UU = sys_.solve(np.stack([sys_.rhs(R), sys_.rhs(R2)]), np.stack([C, C * 2]))
    np.testing.assert_allclose(UU[1], dense_solve(sys_, R2, C * 2), atol=1e-10)
    np.testing.assert_allclose(UU[0], U, atol=1e-12)
    # one constraint set broadcast to every frame
    UB = sys_.solve(np.stack([sys_.rhs(R), sys_.rhs(R2)]), C)
    np.testing.assert_allclose(UB[1], dense_solve(sys_, R2, C), atol=1e-10)


def test_soft_constraints_add_their_terms_with_lambda(R):
    lam = np.array([0.5, 3.0])
    sys_ = ArapSystem(V, F, [0], "uniform", soft=[2, 3], soft_weights=lam)
    St = V[[2, 3]] + [[0.0, 0.5, 0.0], [0.3, 0.0, 0.0]]
    U = sys_.solve(sys_.rhs(R), V[[0]], St)
    np.testing.assert_allclose(U, dense_solve(sys_, R, V[[0]], [2, 3], lam, St), atol=1e-10)
    assert sys_.soft_energy(U, St) == pytest.approx(np.sum(lam * np.sum((U[[2, 3]] - St) ** 2, axis=1)))
    UU = sys_.solve(np.stack([sys_.rhs(R)] * 2), np.stack([V[[0]]] * 2), np.stack([St, St * 0 + V[[2, 3]]]))
    np.testing.assert_allclose(UU[0], U, atol=1e-12)
    np.testing.assert_allclose(UU[1], dense_solve(sys_, R, V[[0]], [2, 3], lam, V[[2, 3]]), atol=1e-10)
    with pytest.raises(UsageError, match=r"soft_targets: expected \(s, 3\) positions for the soft constraints, got none"):
        sys_.solve(sys_.rhs(R), V[[0]])
    one = ArapSystem(V, F, [0], "uniform", soft=[2], soft_weights=2.0)
    np.testing.assert_array_equal(one.soft_weights, [2.0])
    assert ArapSystem(V, F, [0]).soft_energy(V, None) == 0.0


@pytest.mark.parametrize("bad,msg", [
    (dict(soft=[0]), "soft: expected vertices not in 'constrained', got an overlap"),
    (dict(soft=[2], soft_weights=-1.0), "soft_weights: expected finite non-negative weights"),
    (dict(soft=[2], soft_weights=np.inf), "soft_weights: expected finite non-negative weights"),
    (dict(weights="harmonic"), "weights: expected 'uniform' or 'cotan', got 'harmonic'"),
    (dict(weights=3), "weights: expected 'uniform', 'cotan' or a sparse matrix, got int"),
])
def test_system_errors(bad, msg):
    kw = dict(weights="uniform")
    kw.update(bad)
    with pytest.raises(UsageError) as e:
        ArapSystem(V, F, [0], kw.pop("weights"), **kw)
    assert str(e.value) == msg


def test_a_sparse_weight_matrix_is_used_as_given(R):
    import scipy.sparse as sp
    W = ArapSystem(V, F, [0], "uniform").W * 2.0
    sys_ = ArapSystem(V, F, [0, 4], sp.csr_matrix(W))
    assert sys_.weights == "custom"
    C = V[[0, 4]] + 0.1
    np.testing.assert_allclose(sys_.solve(sys_.rhs(R), C), dense_solve(sys_, R, C), atol=1e-10)
    with pytest.raises(UsageError, match=r"weights: expected an \(6, 6\) sparse matrix, got \(5, 5\)"):
        ArapSystem(V, F, [0], sp.identity(5, format="csr"))


def test_rhs_covariance_and_energy_are_the_written_sums(R):
    sys_ = ArapSystem(V, F, [0], "cotan")
    U = V @ Rotation.from_rotvec([0.1, 0.2, -0.3]).as_matrix().T + np.random.default_rng(0).normal(0, 0.05, V.shape)
    b = np.zeros((6, 3))
    S = np.zeros((6, 3, 3))
    for i, j in directed_edges(F):
        w = weight_of(sys_, i, j)
        b[i] += 0.5 * w * (R[i] + R[j]) @ (V[i] - V[j])
        S[i] += w * np.outer(U[j] - U[i], V[j] - V[i])
    np.testing.assert_allclose(sys_.rhs(R), b, atol=1e-12)
    np.testing.assert_allclose(sys_.covariance(U), S, atol=1e-12)
    assert sys_.energy(U, R) == pytest.approx(written_energy(sys_, U, R), rel=1e-12)
    e, b2 = sys_.energy_rhs(U, R)
    assert e == pytest.approx(written_energy(sys_, U, R), rel=1e-12)
    np.testing.assert_allclose(b2, b, atol=1e-12)
    # another rest shape: the sums with its edges
    Vr = V * 1.1
    b3 = np.zeros((6, 3))
    for i, j in directed_edges(F):
        b3[i] += 0.5 * weight_of(sys_, i, j) * (R[i] + R[j]) @ (Vr[i] - Vr[j])
    np.testing.assert_allclose(sys_.rhs(R, Vr), b3, atol=1e-12)
    np.testing.assert_allclose(sys_.rhs(np.stack([R, R]), np.stack([V, Vr])), np.stack([b, b3]), atol=1e-12)
    np.testing.assert_allclose(sys_.rhs(np.stack([R, R]), Vr), np.stack([b3, b3]), atol=1e-12)
    np.testing.assert_allclose(sys_.rhs(np.stack([R])), b[None], atol=1e-12)
    assert sys_.energy(U, R, V_rest=Vr) == pytest.approx(written_energy(sys_, U, R, Vr), rel=1e-12)
    # the energy with fitted rotations: the best ones (SVD of the covariances, written out)
    Rf = []
    for Si in S:
        u, _, vt = np.linalg.svd(Si)
        d = np.sign(np.linalg.det(u @ vt))
        Rf.append(u @ np.diag([1, 1, d]) @ vt)
    np.testing.assert_allclose(sys_.fit(U), np.array(Rf), atol=1e-6)
    assert sys_.energy(U) == pytest.approx(written_energy(sys_, U, np.array(Rf)), rel=1e-6)


def test_tie_break_adds_a_scaled_identity():
    S = np.array([np.diag([3.0, 0.0, 0.0]), np.zeros((3, 3))])
    out = tie_break(S.copy())
    np.testing.assert_allclose(out[0], np.diag([3.0, 0, 0]) + TIE_BREAK * 3.0 * np.eye(3))
    np.testing.assert_array_equal(out[1], np.zeros((3, 3)))


@pytest.mark.parametrize("ids,msg", [
    ([0.5], "constrained: expected integer vertex ids, got dtype float64"),
    (["a"], "constrained: expected integer vertex ids, got dtype <U1"),
    ([0, 6], "constrained: expected vertex ids in [0, 6), got 6"),
    ([-1], "constrained: expected vertex ids in [0, 6), got -1"),
    ([2, 1, 2], "constrained: expected distinct vertex ids, got 2 twice"),
])
def test_check_ids_errors(ids, msg):
    with pytest.raises(UsageError) as e:
        check_ids(ids, 6)
    assert str(e.value) == msg


def test_check_ids_accepts():
    np.testing.assert_array_equal(check_ids([3.0, 1.0], 6), [3, 1])
    assert check_ids([3.0], 6).dtype == np.int64
    assert check_ids(None, 6).size == 0 and check_ids([], 6).dtype == np.int64
    np.testing.assert_array_equal(check_ids(np.array([[1], [2]], np.int32), 6, "soft"), [1, 2])
    with pytest.raises(UsageError, match="soft: expected vertex ids"):
        check_ids([9], 6, "soft")


def test_isolated_vertices_are_anchored_where_the_caller_puts_them(R):
    V7 = np.vstack([V, [[5.0, 5, 5]]])
    sys_ = ArapSystem(V7, F, [0, 4], "uniform")
    np.testing.assert_array_equal(sys_.auto_anchored, [6])
    np.testing.assert_array_equal(sys_.constrained, [0, 4, 6])
    np.testing.assert_array_equal(sys_.user_constrained, [0, 4])
    np.testing.assert_array_equal(sys_.free, [1, 2, 3, 5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the Deformer is a library call: it validates without warning
        d = Deformer(V7, F, [0, 4])
    r = d.solve(V7[[0, 4]] + 1.0, iterations=2)
    np.testing.assert_array_equal(r.vertices[6], V7[6])


# ------------------------------------------------------------------ Deformer
@pytest.fixture
def deformer():
    return Deformer(V, F, [0, 4], "uniform", soft=[1], soft_weights=0.5)


@pytest.mark.parametrize("call,msg", [
    (lambda d: d.solve(np.zeros((3, 3))), "targets: expected shape (2, 3) for 2 constrained vertices, got (3, 3)"),
    (lambda d: d.solve(np.full((2, 3), np.nan)), "targets: expected finite positions, got NaN or inf"),
    (lambda d: d.solve(V[[0, 4]], soft_targets=np.zeros((2, 3))), "soft_targets: expected shape (1, 3), got (2, 3)"),
    (lambda d: d.energy(np.zeros((5, 3))), "U: expected shape (6, 3), got (5, 3)"),
    (lambda d: d.solve(V[[0, 4]], init="zero"),
     "init: expected 'rest', 'subspace', 'linear', 'two_pass' or an (n, 3) array, got 'zero'"),
    (lambda d: d.solve(V[[0, 4]], init=np.zeros((5, 3))), "init: expected an array of shape (6, 3), got (5, 3)"),
    (lambda d: d.solve(V[[0, 4]], init=np.full((6, 3), np.inf)), "init: expected finite positions, got NaN or inf"),
    (lambda d: d.solve(V[[0, 4]], iterations=-1), "iterations: expected a non-negative integer, got -1"),
    (lambda d: d.solve(V[[0, 4]], iterations=2.0), "iterations: expected a non-negative integer, got 2.0"),
    (lambda d: d.solve(V[[0, 4]], method="newton"),
     "method: expected 'als', 'subspace', 'linear' or 'two_pass', got 'newton'"),
])
def test_deformer_errors(deformer, call, msg):
    with pytest.raises(UsageError) as e:
        call(deformer)
    assert str(e.value) == msg


def test_deformer_construction_errors():
    with pytest.raises(UsageError) as e:
        Deformer(V, F, [0], "harmonic")
    assert str(e.value) == "weights: expected 'uniform' or 'cotan', got 'harmonic'"
    with pytest.raises(UsageError) as e:
        Deformer(np.stack([V, V]), F, [0])
    assert str(e.value) == "V: expected one mesh (n, 3), got 2 frames"


def test_deformer_solve_reports_what_it_ran(deformer):
    tg = V[[0, 4]] + [[0.3, 0, 0], [0, 0, 0.4]]
    seen = []
    r = deformer.solve(tg, iterations=50, tol=1e-4, callback=lambda k, U, e: seen.append((k, e)))
    assert r.method == "als" and r.converged and 1 <= r.iterations < 50
    assert [k for k, _ in seen] == list(range(1, r.iterations + 1))
    assert [e for _, e in seen] == r.energies
    assert set(r.timings) == {"init", "solve", "per_iteration"}
    assert r.timings["per_iteration"] == pytest.approx(r.timings["solve"] / r.iterations)
    np.testing.assert_array_equal(r.vertices[[0, 4]], tg)
    St = deformer.system.V[[1]]
    assert r.energies[-1] == pytest.approx(deformer.system.energy(r.vertices, r.rotations)
                                           + deformer.system.soft_energy(r.vertices, St), rel=1e-9)
    np.testing.assert_allclose(r.rotations, deformer.system.fit(r.vertices), atol=1e-12)
    full = deformer.solve(tg, iterations=7, tol=0)
    assert full.iterations == 7 and not full.converged and len(full.energies) == 7
    zero = deformer.solve(tg, iterations=0)
    assert zero.iterations == 0 and zero.energies == []
    expected = V.copy()
    expected[[0, 4]] = tg
    np.testing.assert_array_equal(zero.vertices, expected)  # init "rest": the rest mesh with the targets
    for m in ("linear", "two_pass", "subspace"):
        one = deformer.solve(tg, method=m)
        assert one.method == m and one.iterations == 0 and one.converged and len(one.energies) == 1
        assert one.timings["solve"] == 0.0 and one.timings["per_iteration"] == 0.0
        np.testing.assert_allclose(one.rotations, deformer.system.fit(one.vertices), atol=1e-12)


def test_initial_guesses(deformer):
    tg = V[[0, 4]] + 0.2
    U, R0 = deformer.initial_guess(tg, "linear")
    np.testing.assert_allclose(U, deformer.linear(tg), atol=1e-12)
    assert R0 is None
    U, R0 = deformer.initial_guess(tg, "two_pass")
    np.testing.assert_allclose(U, deformer.two_pass(tg)[0], atol=1e-12)
    assert R0 is None
    warm = V + 0.05
    U, _ = deformer.initial_guess(tg, warm)
    want = warm.copy()
    want[[0, 4]] = tg
    np.testing.assert_array_equal(U, want)
    np.testing.assert_array_equal(warm, V + 0.05)  # not changed in place
    # the linear step is the global step with identity rotations (written out here)
    I = np.broadcast_to(np.eye(3), (6, 3, 3))
    sys_ = ArapSystem(V, F, [0, 4], "uniform")
    np.testing.assert_allclose(Deformer(V, F, [0, 4]).linear(tg), dense_solve(sys_, I, tg), atol=1e-10)
