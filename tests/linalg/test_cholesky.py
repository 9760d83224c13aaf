"""Sparse Cholesky layer: every available backend solves, batched columns, clear errors."""

import numpy as np
import pytest
import scipy.sparse as sp

from meshhelpers import icosphere
from meshseq.errors import ConstraintError, UsageError
from meshseq.geometry import laplacian
from meshseq.linalg import CholeskyFactor, available_backends, factor_spd

SOLVE_RTOL = 1e-9


def _spd(rng):
    V, F = icosphere(2)
    L = laplacian(V, F, "cotan")
    return (L + sp.diags(np.full(len(V), 1e-2))).tocsc()


@pytest.mark.parametrize("backend", available_backends())
def test_backends_solve(backend, rng):
    A = _spd(rng)
    f = CholeskyFactor(A, backend=backend)
    assert f.backend == backend
    B = rng.normal(size=(A.shape[0], 7))
    X = f.solve(B)
    assert X.shape == B.shape
    assert np.abs(A @ X - B).max() <= SOLVE_RTOL * np.abs(B).max() * 1e3
    x = f(B[:, 0])
    assert x.shape == (A.shape[0],) and np.allclose(x, X[:, 0], rtol=1e-10, atol=1e-12)


def test_backends_agree(rng):
    A = _spd(rng)
    B = rng.normal(size=(A.shape[0], 3))
    X = [CholeskyFactor(A, backend=b).solve(B) for b in available_backends()]
    for Y in X[1:]:
        assert np.abs(Y - X[0]).max() <= 1e-8 * np.abs(X[0]).max()


@pytest.mark.parametrize("backend", available_backends())
def test_singular_is_constraint_error(backend):
    V, F = icosphere(1)
    L = laplacian(V, F, "uniform")  # constant null space
    with pytest.raises(ConstraintError, match="singular"):
        CholeskyFactor(L, backend=backend)


def test_bad_arguments(rng):
    A = _spd(rng)
    with pytest.raises(UsageError, match="backend"):
        factor_spd(A, backend="magma")
    with pytest.raises(UsageError, match="square"):
        CholeskyFactor(sp.random(4, 5, density=0.5, random_state=1))
    with pytest.raises(UsageError, match="rows"):
        CholeskyFactor(A).solve(np.ones(3))


def test_auto_backend_and_override(rng, monkeypatch):
    names = available_backends()
    A = _spd(rng)
    assert CholeskyFactor(A).backend == names[0]
    monkeypatch.setenv("MESHSEQ_CHOLESKY", names[-1])
    assert CholeskyFactor(A).backend == names[-1]
    monkeypatch.setenv("MESHSEQ_CHOLESKY", "not-a-backend")
    assert CholeskyFactor(A).backend == names[0]
