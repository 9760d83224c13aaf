"""Per-frame reconstruction (paper §3 step 5, eq. 1) against a dense weighted least-squares solve.

For rest positions ``v``, rotations ``D_i`` and fixed handle positions, the frame minimizes
``sum_i sum_{j in N_i} w_ij ||(u_j - u_i) - D_i (v_j - v_i)||^2``.  The reference stacks one row per directed
edge and calls ``numpy.linalg.lstsq``; the propagated solve builds its rotations from half-angle logs
interpolated with the keyframe weights, here rebuilt with ``scipy.spatial.transform.Rotation`` in each
vertex's local frame.  The distortion is eq. (2) with per-vertex SVD rotations over ``sum w |v_j - v_i|^2``.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.datasets.twist_bar import twist_bar
from meshseq.geometry import edge_weights, local_frames
from meshseq.rotations.quaternion import make_sign_continuous, matrix_to_quat_wxyz, quat_log
from meshseq.spacetime.reconstruct import FrameSystem

ATOL = 1e-8


@pytest.fixture(scope="module")
def frames():
    b = twist_bar(frames=3, angle=50.0, cross_divisions=3, length_divisions=5)
    con = np.unique(np.r_[b.groups["bottom"], b.groups["top"]])  # the FrameSystem's order of its rows
    return b.vertices, b.faces, con


def directed_edges(W):
    W = W.tocoo()
    keep = W.row != W.col
    return W.row[keep], W.col[keep], W.data[keep]


def dense_solve(V, D, con, Uc, W):
    """argmin over the free vertices, by lstsq on the stacked (sqrt-weighted) edge relations."""
    n = V.shape[0]
    i, j, w = directed_edges(W)
    A = np.zeros((i.size, n))
    A[np.arange(i.size), j] += 1.0
    A[np.arange(i.size), i] -= 1.0
    rhs = np.einsum("eab,eb->ea", D[i], V[j] - V[i])
    sw = np.sqrt(w)[:, None]
    free = np.setdiff1d(np.arange(n), con)
    rhs = rhs - A[:, con] @ Uc
    x = np.linalg.lstsq(sw * A[:, free], sw * rhs, rcond=None)[0]
    U = np.empty_like(V)
    U[free], U[con] = x, Uc
    return U


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_solve_is_the_least_squares_of_eq1(frames, weights):
    Vs, F, con = frames
    rng = np.random.default_rng(5)
    sys_ = FrameSystem(F, Vs.shape[1], con, weights=weights)
    D = Rotation.from_rotvec(rng.normal(scale=0.4, size=(Vs.shape[0] * Vs.shape[1], 3))).as_matrix()
    D = D.reshape(Vs.shape[0], Vs.shape[1], 3, 3)
    Uc = Vs[:, con] + rng.normal(scale=0.2, size=(Vs.shape[0], con.size, 3))
    U = sys_.solve(Vs, D, Uc)
    for t in range(Vs.shape[0]):
        want = dense_solve(Vs[t], D[t], con, Uc[t], edge_weights(Vs[t], F, weights))
        assert np.abs(U[t] - want).max() <= ATOL, t
    # identity rotations: no right-hand side beyond L v (D=None is that case)
    U = sys_.solve(Vs, None, Uc)
    I = np.broadcast_to(np.eye(3), D.shape)
    for t in range(Vs.shape[0]):
        want = dense_solve(Vs[t], I[t], con, Uc[t], edge_weights(Vs[t], F, weights))
        assert np.abs(U[t] - want).max() <= ATOL, t


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_propagated_solve_rotates_by_the_interpolated_logs_in_local_frames(frames, weights):
    Vs, F, con = frames
    T, n = Vs.shape[:2]
    rng = np.random.default_rng(8)
    sys_ = FrameSystem(F, n, con, weights=weights)
    K = 2
    rotvec_keys = rng.normal(scale=0.5, size=(K, n, 3))  # Q_i^k, in the local frames
    keyvals = rotvec_keys.reshape(K, -1) / 2.0  # half-angle logs, the documented convention
    C = rng.uniform(size=(T, K))
    Uc = Vs[:, con] + rng.normal(scale=0.1, size=(T, con.size, 3))
    U = sys_.solve_propagated(Vs, C, keyvals, Uc)
    for t in range(T):
        Fr = local_frames(Vs[t], F)
        Q = Rotation.from_rotvec(np.einsum("k,kni->ni", C[t], rotvec_keys)).as_matrix()
        D = Fr @ Q @ np.swapaxes(Fr, -1, -2)
        want = dense_solve(Vs[t], D, con, Uc[t], edge_weights(Vs[t], F, weights))
        assert np.abs(U[t] - want).max() <= ATOL, t


def test_key_logs_round_trip_through_the_propagated_solve(frames):
    # the logs of the rotations of a keyframe (sign-continuous quaternions) give back that keyframe's solve
    Vs, F, con = frames
    n = Vs.shape[1]
    rng = np.random.default_rng(9)
    sys_ = FrameSystem(F, n, con)
    R = Rotation.from_rotvec(rng.normal(scale=0.6, size=(n, 3))).as_matrix()[None]
    Fr = local_frames(Vs[1], F)[None]
    logs = quat_log(make_sign_continuous(matrix_to_quat_wxyz(np.swapaxes(Fr, -1, -2) @ R @ Fr), axis=0))
    Uc = Vs[1:2, con]
    a = sys_.solve_propagated(Vs[1:2], np.ones((1, 1)), logs.reshape(1, -1), Uc)
    b = sys_.solve(Vs[1:2], R, Uc)
    assert np.abs(a - b).max() <= ATOL


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_distortion_is_eq2_over_the_rest_energy(frames, weights):
    Vs, F, con = frames
    rng = np.random.default_rng(2)
    sys_ = FrameSystem(F, Vs.shape[1], con, weights=weights)
    Us = Vs + rng.normal(scale=0.05, size=Vs.shape)
    Us[0] = Vs[0] @ Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix().T + 1.0  # rigid: no distortion
    got = sys_.distortion(Vs, Us)
    for t in range(Vs.shape[0]):
        W = edge_weights(Vs[t], F, weights)
        i, j, w = directed_edges(W)
        e, ev = Us[t][j] - Us[t][i], Vs[t][j] - Vs[t][i]
        S = np.zeros((Vs.shape[1], 3, 3))
        np.add.at(S, i, w[:, None, None] * e[:, :, None] * ev[:, None, :])
        Uu, _, Vt = np.linalg.svd(S)  # the best proper rotation of each vertex (Kabsch)
        Uu[:, :, 2] *= np.sign(np.linalg.det(Uu @ Vt))[:, None]
        Rb = Uu @ Vt
        E = np.sum(w * np.sum((e - np.einsum("eab,eb->ea", Rb[i], ev)) ** 2, axis=1))
        want = E / np.sum(w * np.sum(ev**2, axis=1))
        assert got[t] == pytest.approx(want, rel=1e-9, abs=1e-14), t
    assert got[0] <= 1e-12 and got[1] > 1e-3
