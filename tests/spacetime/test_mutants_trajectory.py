"""Handle trajectories (paper §3.1, eq. 5) against a dense least-squares solve and scipy's rotation logs.

``edit_trajectories`` gives every handle a rotation per frame (keyframe rigid fits, interpolated through
logarithms relative to the handle's own moving frame) and a centroid curve that solves, with the keyframe
centroids fixed, ``c^l - c^t = G^t (c_hat^l - c_hat^t)`` for ``l = t +- 1`` in least squares.  Here the
moving frames and key rotations come from an SVD written out, the logarithms from
``scipy.spatial.transform.Rotation``, and the curve from ``numpy.linalg.lstsq`` on the stacked relations.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.spacetime.interpolation import key_weights
from meshseq.spacetime.trajectory import edit_trajectories, local_translation_trajectories

ATOL = 1e-9


def kabsch(P, Q):
    """R with Q - mean(Q) ~ (P - mean(P)) R^T."""
    P, Q = P - P.mean(0), Q - Q.mean(0)
    U, _, Vt = np.linalg.svd(Q.T @ P)
    return U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt


@pytest.fixture(scope="module")
def motion():
    """Two handles of 5 points each moving smoothly and turning over 24 frames; keys at 4, 12, 20."""
    rng = np.random.default_rng(11)
    T, k = 24, 5
    base = [rng.normal(size=(k, 3)), rng.normal(size=(k, 3)) + [3.0, 0, 0]]
    P = np.empty((T, 2 * k, 3))
    for t in range(T):
        for j, B in enumerate(base):
            R = Rotation.from_rotvec([0.03 * t, 0.02 * t * (j + 1), -0.01 * t]).as_matrix()
            P[t, j * k:(j + 1) * k] = B @ R.T + [0.1 * t, np.sin(0.2 * t), 0.05 * t * j]
    keys = np.array([4, 12, 20])
    P_keys = P[keys].copy()
    for i, kf in enumerate(keys):  # edit: turn and move each handle at the keys
        for j in range(2):
            s = slice(j * k, (j + 1) * k)
            Rk = Rotation.from_rotvec(rng.normal(scale=0.3, size=3)).as_matrix()
            c = P_keys[i, s].mean(0)
            P_keys[i, s] = (P_keys[i, s] - c) @ Rk.T + c + rng.normal(scale=0.5, size=3)
    slices = [slice(0, k), slice(k, 2 * k)]
    return P, keys, P_keys, slices


def test_rotations_are_the_key_fits_interpolated_in_the_moving_frames(motion):
    P, keys, P_keys, slices = motion
    T = P.shape[0]
    C, reached = key_weights(T, [(int(f), None) for f in keys], "hold")
    P_new, info = edit_trajectories(P, keys, P_keys, C, reached, slices)
    G = info["rotations"]
    for j, s in enumerate(slices):
        H = np.stack([kabsch(P[0, s], P[t, s]) for t in range(T)])
        Gk = np.stack([kabsch(P[f, s], P_keys[i, s]) for i, f in enumerate(keys)])
        logs = Rotation.from_matrix(np.swapaxes(H[keys], 1, 2) @ Gk @ H[keys]).as_rotvec()
        for t in range(T):
            Qt = Rotation.from_rotvec(C[t] @ logs).as_matrix()
            assert np.abs(G[t, j] - H[t] @ Qt @ H[t].T).max() <= 1e-8, (j, t)


def test_centroids_solve_the_eq5_least_squares_with_keys_fixed(motion):
    P, keys, P_keys, slices = motion
    T = P.shape[0]
    C, reached = key_weights(T, [(int(f), None) for f in keys], "hold")
    P_new, info = edit_trajectories(P, keys, P_keys, C, reached, slices)
    G, c = info["rotations"], info["centroids"]
    free = np.setdiff1d(np.arange(T), keys)
    for j, s in enumerate(slices):
        ch = P[:, s].mean(1)
        fixed = {int(f): P_keys[i, s].mean(0) for i, f in enumerate(keys)}
        rows, rhs = [], []
        for t in range(T):
            for l in (t - 1, t + 1):
                if not 0 <= l < T:
                    continue
                # c_l - c_t = G_t (ch_l - ch_t), unknowns are the free frames' centroids
                row = np.zeros(T)
                row[l] += 1.0
                row[t] -= 1.0
                b = G[t, j] @ (ch[l] - ch[t])
                for f, cf in fixed.items():
                    b = b - row[f] * cf
                rows.append(row[free])
                rhs.append(b)
        x = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
        assert np.abs(c[free, j] - x).max() <= ATOL
        for f, cf in fixed.items():
            assert np.abs(c[f, j] - cf).max() <= ATOL
        # the vertices ride rigidly on the curve: p = c + G (p_hat - c_hat)
        for t in free:
            want = c[t, j] + (P[t, s] - ch[t]) @ G[t, j].T
            assert np.abs(P_new[t, s] - want).max() <= ATOL
    assert np.array_equal(P_new[keys], P_keys)


def test_frames_no_keyframe_reaches_keep_the_original(motion):
    P, keys, P_keys, slices = motion
    T = P.shape[0]
    C, reached = key_weights(T, [(12, (9, 15))], "none")
    P_new, _ = edit_trajectories(P, keys[1:2], P_keys[1:2], C, reached, slices)
    assert not reached[:8].any() and not reached[17:].any()
    assert np.array_equal(P_new[~reached], P[~reached])
    assert np.abs(P_new[12] - P_keys[1]).max() == 0.0
    assert np.abs(P_new[10] - P[10]).max() > 1e-3


def test_local_translation_baseline_adds_the_interpolated_key_displacements(motion):
    P, keys, P_keys, slices = motion
    T = P.shape[0]
    C, _ = key_weights(T, [(int(f), None) for f in keys], "hold")
    out = local_translation_trajectories(P, keys, P_keys, C)
    D = P_keys - P[keys]
    want = P + np.einsum("tk,kvi->tvi", C, D)
    assert np.abs(out - want).max() <= ATOL
