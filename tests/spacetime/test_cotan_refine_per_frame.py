"""FrameSystem.refine with cotan weights (one factorization per frame for all its ALS iterations) against
ALS written out independently: per frame and iteration, cotan weights, covariances, SVD rotations,
the right-hand side and a scipy spsolve."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from meshseq.datasets import walker
from meshseq.geometry import cotan_weights
from meshseq.spacetime.reconstruct import MATRIX_CACHE, FrameSystem


def _rotations_svd(W, V, U):
    C = W.tocoo()
    S = np.zeros((V.shape[0], 3, 3))
    np.add.at(S, C.row, C.data[:, None, None] * ((U[C.col] - U[C.row])[:, :, None] * (V[C.col] - V[C.row])[:, None, :]))
    X, _, Yt = np.linalg.svd(S)
    R = X @ Yt
    flip = np.linalg.det(R) < 0
    X[flip, :, 2] *= -1
    return X @ Yt


def _als_reference(F, con, V, U, iterations):
    n = V.shape[0]
    free = np.setdiff1d(np.arange(n), con)
    W = cotan_weights(V, F)
    L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    C = W.tocoo()
    for _ in range(iterations):
        R = _rotations_svd(W, V, U)
        e = V[C.row] - V[C.col]  # b_i = sum_j w_ij/2 (R_i + R_j)(v_i - v_j)
        contrib = 0.5 * C.data[:, None] * np.einsum("kab,kb->ka", R[C.row] + R[C.col], e)
        b = np.zeros((n, 3))
        np.add.at(b, C.row, contrib)
        U = U.copy()
        U[free] = spla.spsolve(L[free][:, free].tocsc(), b[free] - L[free][:, con] @ U[con])
    return U


@pytest.mark.parametrize("frames", [3, MATRIX_CACHE + 3])  # cached matrices, then the streamed factor
def test_cotan_refine_matches_independent_als(frames, rng):
    seq = walker(frames=frames, resolution=0.6)
    Vs, F = seq.vertices, seq.faces
    con = np.unique(np.concatenate([seq.groups[g] for g in ("foot_fl", "foot_hr", "head")]))
    Us = Vs + rng.normal(scale=0.01, size=Vs.shape)
    sys_ = FrameSystem(F, Vs.shape[1], con, weights="cotan")
    out = sys_.refine(Vs, Us, 3)
    d = float(np.linalg.norm(Vs[0].max(0) - Vs[0].min(0)))
    for t in range(frames):
        ref = _als_reference(F, con, Vs[t], Us[t], 3)
        assert np.abs(out[t] - ref).max() <= 1e-8 * d
    assert sys_.n_factorizations <= frames + 1  # once per frame (and the template), not once per iteration
