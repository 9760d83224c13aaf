"""Issue 15, the default edit's fast paths checked against plain computations (not against themselves)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from meshseq.datasets import twist_bar
from meshseq.geometry.adjacency import edges


@pytest.mark.parametrize("flag", ["0", "1"])  # numba kernel, numpy path
@pytest.mark.parametrize("n_rows", [1, 4, 7, 30])  # below, at and off the kernel's 4-row step
def test_rows_product_is_a_plain_matrix_product(monkeypatch, flag, n_rows):
    from meshseq.spacetime._kernels import rows_product

    monkeypatch.setenv("MESHSEQ_NO_NUMBA", flag)
    rng = np.random.default_rng(n_rows)
    X = rng.normal(size=(40, 9))
    rows = rng.choice(40, size=n_rows, replace=False)  # any order
    M = rng.normal(size=(n_rows, 5))
    want = np.array([[sum(M[r, a] * X[rows[r], c] for r in range(n_rows)) for c in range(9)] for a in range(5)])
    assert np.allclose(rows_product(M, X, rows), want, rtol=1e-13, atol=1e-13)


def test_edges_are_the_unique_sorted_pairs_of_the_faces():
    rng = np.random.default_rng(3)
    F = rng.integers(0, 30, size=(80, 3))
    F[5] = [4, 4, 9]  # a face with a repeated vertex adds one edge
    want = sorted({tuple(sorted((int(f[a]), int(f[b])))) for f in F for a, b in ((0, 1), (1, 2), (2, 0)) if f[a] != f[b]})
    got = edges(F)
    assert got.dtype == np.int64 and got.tolist() == [list(e) for e in want]
    assert edges(np.zeros((0, 3), np.int64)).shape == (0, 2)


def test_uniform_frame_system_matrix_is_the_adjacency_laplacian():
    from meshseq.spacetime.reconstruct import FrameSystem

    bar = twist_bar(frames=2, angle=30, cross_divisions=3, length_divisions=5)
    n = bar.n_vertices
    sys_ = FrameSystem(bar.faces, n, bar.groups["bottom"], "uniform")
    W, d, L = sys_.matrices(None)[:3]
    A = np.zeros((n, n))
    for a, b in edges(bar.faces):
        A[a, b] = A[b, a] = 1.0
    assert np.array_equal(W.toarray(), A) and np.array_equal(d, A.sum(axis=1))
    assert np.array_equal(L.toarray(), np.diag(A.sum(axis=1)) - A) and sp.isspmatrix_csr(W)
