"""Quaternions (wxyz), logarithms, sign continuity and Hermite weights."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meshseq.rotations.quaternion import (
    hermite_coefficients,
    hermite_interpolate,
    log_to_matrix,
    make_sign_continuous,
    matrix_to_log,
    matrix_to_quat_wxyz,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_wxyz_to_matrix,
)

TOL = 1e-12


def random_rotations(rng, k):
    q = rng.normal(size=(k, 4))
    return quat_wxyz_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def test_identity_and_quarter_turn():
    assert np.allclose(matrix_to_quat_wxyz(np.eye(3)), [1, 0, 0, 0])
    Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    q = matrix_to_quat_wxyz(Rz)
    assert np.allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    assert np.allclose(quat_log(q), [0, 0, np.pi / 4])


def test_half_turns_are_stable():
    # 180 degrees about each axis: the trace is -1, the hard case of a naive conversion
    for R in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])):
        assert np.allclose(quat_wxyz_to_matrix(matrix_to_quat_wxyz(R)), R, atol=TOL)


def test_round_trips(rng):
    R = random_rotations(rng, 200)
    q = matrix_to_quat_wxyz(R)
    assert np.all(q[:, 0] >= 0)
    assert np.allclose(np.linalg.norm(q, axis=1), 1)
    assert np.allclose(quat_wxyz_to_matrix(q), R, atol=1e-10)
    assert np.allclose(quat_exp(quat_log(q)), q, atol=1e-10)
    assert np.allclose(log_to_matrix(matrix_to_log(R)), R, atol=1e-10)


def test_product_matches_matrices(rng):
    A, B = random_rotations(rng, 50), random_rotations(rng, 50)
    qa, qb = matrix_to_quat_wxyz(A), matrix_to_quat_wxyz(B)
    assert np.allclose(quat_wxyz_to_matrix(quat_multiply(qa, qb)), A @ B, atol=1e-10)


def test_sign_continuity_never_flips():
    # a rotation about z sweeping through 180 degrees: canonical quaternions flip sign at the half turn
    ang = np.linspace(0, 2 * np.pi * 0.9, 40)
    q = np.stack([np.cos(ang / 2), 0 * ang, 0 * ang, np.sin(ang / 2)], 1)
    canon = matrix_to_quat_wxyz(quat_wxyz_to_matrix(q))
    assert np.any(np.sum(canon[1:] * canon[:-1], axis=1) < 0)
    fixed = make_sign_continuous(canon)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=1) >= 0)
    # logs of the fixed keys grow monotonically: interpolation goes the short way
    ln = np.linalg.norm(quat_log(fixed), axis=1)
    assert np.all(np.diff(ln) > 0)
    assert np.allclose(ln, ang / 2)


def test_hermite_interpolates_keys_and_partition_of_unity(rng):
    tk = np.array([0.0, 3.0, 4.0, 11.0, 20.0])
    t = np.arange(21.0)
    C = hermite_coefficients(tk, t)
    assert np.allclose(C.sum(axis=1), 1.0)
    assert np.allclose(C[tk.astype(int)], np.eye(5))
    keys = rng.normal(size=(5, 7, 3))
    X = hermite_interpolate(tk, keys, t)
    assert X.shape == (21, 7, 3)
    assert np.allclose(X[tk.astype(int)], keys)


def test_hermite_reproduces_lines_inside_with_one_sided_ends():
    tk = np.array([0.0, 2.0, 7.0, 9.0])
    t = np.linspace(0, 9, 37)
    C = hermite_coefficients(tk, t, end_tangents="one_sided")
    # Catmull-Rom on a non-uniform grid reproduces linear functions
    assert np.allclose(C @ (2 * tk + 1), 2 * t + 1)


def test_hermite_rejects_unsorted_keys():
    with pytest.raises(ValueError):
        hermite_coefficients([0.0, 0.0], [0.0])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: sum(x * x for x in v) > 1e-3))
def test_log_exp_property(v):
    q = np.array(v) / np.linalg.norm(v)
    l = quat_log(q)
    assert np.linalg.norm(l) <= np.pi + 1e-12
    assert np.allclose(quat_exp(l), q, atol=1e-9)


def test_spacetime_kernels_match_numpy_paths(monkeypatch, rng):
    from meshseq.datasets import twist_bar
    from meshseq.geometry import edge_weights, local_frames, one_rings
    from meshseq.spacetime import _kernels as K

    seq = twist_bar(frames=4, angle=90, cross_divisions=3, length_divisions=6)
    Vs, F = seq.vertices, seq.faces
    rings = one_rings(F, seq.n_vertices)
    W = edge_weights(Vs[0], F, "cotan")
    Us = Vs + rng.normal(scale=0.01, size=Vs.shape)
    logs = rng.normal(scale=0.3, size=Vs.shape)
    C = rng.random((Vs.shape[0], 2))  # two keyframes' coefficients per frame
    keys = rng.normal(scale=0.3, size=(2,) + Vs.shape[1:])  # the two keyframes' logs
    crow = np.array([0, 5, 7])  # fixed vertices; the others are solved: X's columns 3t..3t+2 are frame t
    rows = np.setdiff1d(np.arange(seq.n_vertices), crow)[::-1].copy()  # any order
    X = rng.normal(size=(rows.size, 3 * Vs.shape[0]))
    Uc = rng.normal(size=(Vs.shape[0], crow.size, 3))
    res = {}
    for flag in ("0", "1"):  # "0": numba kernels, "1": numpy paths; same inputs for both
        monkeypatch.setenv("MESHSEQ_NO_NUMBA", flag)
        Fr = K.local_frames_batch(Vs, F, rings)
        D = K.deltas_batch(Fr, logs)
        res[flag] = [Fr, D, K.rhs_batch(W, Vs, D), K.covariance_batch(W, Vs, Us), *K.energy_batch(W, Vs, Us, D),
                     K.propagated_deltas(Vs, F, rings, C, keys), K.propagated_rhs(W, Vs, F, rings, C, keys),
                     K.propagated_rhs(W, Vs, F, rings, C, keys, rows=rows),
                     K.scatter_solution(X, rows, Uc, crow, seq.n_vertices)]
    for a, b in zip(res["0"], res["1"]):
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12)
    assert np.allclose(res["0"][0][2], local_frames(Vs[2], F), atol=1e-14)
    # independent of both paths: rows taken from the full right-hand side, positions placed by hand
    assert np.array_equal(res["0"][-2], res["0"][-3][rows])
    U = res["0"][-1]
    assert np.array_equal(U[:, crow], Uc) and np.array_equal(U[1, rows[4]], X[4, 3:6])
