"""Rotation fitting: numba (Horn) and numpy (SVD) paths agree, never reflect."""

import numpy as np
import pytest

from meshseq.rotations import fit_rotations
from meshseq.rotations.fit import HAVE_NUMBA

TOL = 1e-9


def _random_rotations(rng, k):
    Q, _ = np.linalg.qr(rng.normal(size=(k, 3, 3)))
    return Q * np.sign(np.linalg.det(Q))[:, None, None]


def test_recovers_rotation(rng):
    R = _random_rotations(rng, 50)
    P = rng.normal(size=(50, 6, 3))
    S = np.einsum("kab,kpb,kpc->kac", R, P, P)  # sum (R p) p^T
    assert np.abs(fit_rotations(S) - R).max() <= TOL


def test_no_reflection(rng):
    S = rng.normal(size=(500, 3, 3))
    S[:100] = -np.abs(S[:100])
    S[100:200] = np.diag([1.0, 1.0, -1.0])  # the reflection itself: best proper rotation is I-like
    R = fit_rotations(S)
    assert np.abs(np.linalg.det(R) - 1).max() <= TOL
    assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() <= TOL


def test_zero_covariance_gives_identity():
    assert np.array_equal(fit_rotations(np.zeros((2, 3, 3))), np.broadcast_to(np.eye(3), (2, 3, 3)))


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_numba_and_numpy_paths_agree(rng, monkeypatch):
    S = rng.normal(size=(2000, 3, 3))
    flat = rng.normal(size=(300, 3, 2)) @ rng.normal(size=(300, 2, 3))  # rank 2: a planar one-ring
    S = np.concatenate([S, flat])
    R1 = fit_rotations(S)
    monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    R2 = fit_rotations(S)
    assert np.abs(R1 - R2).max() <= 1e-8


from hypothesis import given, settings, strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (3, 3), elements=st.floats(-1e3, 1e3, allow_nan=False, width=64)))
@pytest.mark.slow
def test_fit_is_a_proper_rotation_and_optimal(S):
    R = fit_rotations(S[None])[0]
    assert np.abs(R.T @ R - np.eye(3)).max() <= 1e-9
    assert abs(np.linalg.det(R) - 1) <= 1e-9
    # no proper rotation does better: compare with the SVD optimum
    U, sv, Vt = np.linalg.svd(S)
    best = sv[0] + sv[1] + np.sign(np.linalg.det(U @ Vt)) * sv[2]
    assert np.trace(R.T @ S) >= best - 1e-9 * max(1.0, np.abs(S).max())
