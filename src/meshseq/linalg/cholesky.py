"""Sparse Cholesky factorization with batched multi-column solves.

One layer used by every solver in meshseq.  Backends, in the order ``backend="auto"`` tries them:

- ``cholespy``: the cholespy wheel (default install);
- ``cholmod``: scikit-sparse (CHOLMOD; 0.4.16 builds from source against libsuitesparse-dev);
- ``scipy``: ``scipy.sparse.linalg.splu`` (always available, slowest).

Measured here (benchmarks/bench_deform.py, docs/benchmarks.md) CHOLMOD factors 2-3x faster but
cholespy solves about 2x faster, both for the 3 columns of an ALS step and for 1,200 columns of a
sequence; since every solver here factors once and solves many times, cholespy comes first.
Where a matrix of one pattern is factored again and again (cotan weights: one system per frame),
:meth:`CholeskyFactor.refactor` with CHOLMOD reuses the symbolic analysis (ordering, elimination
tree, pattern of the factor) and recomputes only the numbers, several times cheaper than a full
factorization (``spacetime.reconstruct.cotan_backend`` picks CHOLMOD there when it is installed and a backend
is installed; without it the cotan systems use :mod:`._ldl`, which factors many matrices in parallel).
A CHOLMOD factor solves :data:`NUMBA_SOLVE_COLUMNS` or more columns with its explicit ``L L^T`` and the
numba kernel of :mod:`._trisolve` (row-major column blocks on every core).  Measured on the walker's
default edit with 8+ engineers' jobs on the 2 cores (load ~20; docs/benchmarks.md, "Reconstruction
throughput"): its reconstruction stage 11.1 s against 14.6 s with cholespy, the whole edit 39.6 against
43.6 s (medians of 3, interleaved), about the same CPU time; so the per-frame systems of the spacetime
editor use CHOLMOD for uniform weights too.  Under that load neither kernel gets near the matrix-multiply
peak (~1 GFlop/s of ~17 for 1,260 columns).
``MESHSEQ_CHOLESKY=cholmod`` (or ``scipy``) changes what ``"auto"`` picks, when that backend imports.

Examples
--------
>>> import numpy as np, scipy.sparse as sp
>>> A = sp.diags([2.0, 3.0, 4.0]).tocsc()
>>> f = factor_spd(A)
>>> np.allclose(f.solve(np.ones((3, 2))), [[0.5, 0.5], [1/3, 1/3], [0.25, 0.25]])
True
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.errors import ConstraintError, UsageError
from ..core.jit import use_numba
from ._trisolve import llt_solve

__all__ = ["CholeskyFactor", "factor_spd", "available_backends", "default_backend", "SINGULAR_CONDITION"]

#: a factorization whose probe solve gives a condition estimate above this counts as singular
SINGULAR_CONDITION = 1e13
#: CHOLMOD factors solve at least this many columns with the explicit factor and the numba kernel of
#: :mod:`._trisolve` (column blocks on every core); fewer go through CHOLMOD's own solve
NUMBA_SOLVE_COLUMNS = 16


def available_backends() -> list[str]:
    """Names of the backends that import here, in the order ``backend="auto"`` tries them."""
    out = []
    try:
        import cholespy  # noqa: F401

        out.append("cholespy")
    except ImportError:
        pass
    try:
        import sksparse.cholmod  # noqa: F401

        out.append("cholmod")
    except Exception:  # ImportError, or a broken shared library
        pass
    out.append("scipy")
    return out


def default_backend() -> str:
    """What ``backend="auto"`` uses: ``MESHSEQ_CHOLESKY`` when set and importable, else the first available."""
    import os

    names = available_backends()
    want = os.environ.get("MESHSEQ_CHOLESKY", "")
    return want if want in names else names[0]


class CholeskyFactor:
    """Factor a sparse symmetric positive-definite matrix once; solve many right-hand sides.

    Parameters
    ----------
    A : (n, n) sparse matrix
        Symmetric positive definite.
    backend : {"auto", "cholmod", "cholespy", "scipy"}
    cholmod_mode : {"auto", "simplicial", "supernodal"}
        CHOLMOD's factorization kind (ignored by the other backends).  ``simplicial`` refactors
        faster at the sizes of meshes here (see :meth:`refactor`).

    Attributes
    ----------
    n : int
    backend : str
        The backend actually used.
    """

    def __init__(self, A, backend: str = "auto", cholmod_mode: str = "auto"):
        A = sp.csc_matrix(A, dtype=np.float64)
        if A.shape[0] != A.shape[1]:
            raise UsageError(f"A: expected a square matrix, got shape {A.shape}")
        self.n = A.shape[0]
        names = available_backends()
        if backend == "auto":
            backend = default_backend()
        elif backend not in names:
            raise UsageError(f"backend: {backend!r} is not available here (have {names})")
        self.backend = backend
        self.cholmod_mode = cholmod_mode
        self._A = A
        self._llt = None  # CHOLMOD: (Lp, Li, Lx, perm) of the factor, made on the first wide solve
        if backend == "cholmod":
            from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky

            try:
                self._f = cholesky(A, mode=cholmod_mode)
            except CholmodNotPositiveDefiniteError as e:
                raise ConstraintError(
                    "the system is singular: some part of the mesh has no constraint (add a handle on it)"
                ) from e
        elif backend == "cholespy":
            from cholespy import CholeskySolverD, MatrixType

            Acoo = A.tocoo()
            try:
                self._f = CholeskySolverD(
                    self.n,
                    Acoo.row.astype(np.int32),
                    Acoo.col.astype(np.int32),
                    Acoo.data.astype(np.float64),
                    MatrixType.COO,
                )
            except ValueError as e:  # "Matrix is not positive definite!"
                raise ConstraintError(
                    "the system is singular: some part of the mesh has no constraint (add a handle on it)"
                ) from e
        else:
            import scipy.sparse.linalg as spla

            try:
                self._f = spla.splu(A)
            except RuntimeError as e:
                raise ConstraintError(
                    "the system is singular: some part of the mesh has no constraint (add a handle on it)"
                ) from e
        self._probe()

    def _probe(self) -> None:
        """Detect a singular matrix that the backend factored anyway (round-off pivots): one solve with a
        seeded random right-hand side; a huge or non-finite answer means a null space."""
        if self.n == 0:
            return
        b = np.random.default_rng(12345).uniform(0.5, 1.5, size=(self.n, 1))
        x = self.solve(b)
        norm_a = float(abs(self._A).sum(axis=1).max()) or 1.0
        est = float(np.abs(x).max()) * norm_a / float(np.abs(b).max())
        if not np.isfinite(est) or est > SINGULAR_CONDITION:
            raise ConstraintError(
                f"the system is singular (condition estimate {est:.2g}): some part of the mesh has no constraint "
                "(add a handle on it)"
            )

    def refactor(self, A, copy: bool = False) -> "CholeskyFactor":
        """Factor a new matrix ``A`` with the sparsity pattern of the first one (a numeric refactorization).

        CHOLMOD reuses its symbolic analysis (fill-reducing ordering, elimination tree, pattern of the
        factor) and only recomputes the numbers; the other backends factor ``A`` from scratch.  No
        probe solve: a matrix of the same pattern whose factorization breaks down raises
        :class:`~meshseq.errors.ConstraintError`.

        Parameters
        ----------
        A : (n, n) sparse matrix
            Symmetric positive definite, the same pattern as the matrix this factor was built from.
        copy : bool
            Return a new factor and keep this one (CHOLMOD copies its symbolic part); else refactor in place.

        Returns
        -------
        CholeskyFactor
            ``self``, or the new factor when ``copy``.
        """
        A = sp.csc_matrix(A, dtype=np.float64)
        if A.shape != (self.n, self.n):
            raise UsageError(f"A: expected shape {(self.n, self.n)}, got {A.shape}")
        if self.backend != "cholmod":
            if copy:
                return CholeskyFactor(A, backend=self.backend, cholmod_mode=self.cholmod_mode)
            self.__init__(A, backend=self.backend, cholmod_mode=self.cholmod_mode)
            return self
        from sksparse.cholmod import CholmodNotPositiveDefiniteError

        out = self
        if copy:
            out = object.__new__(CholeskyFactor)
            out.__dict__.update(self.__dict__)
        try:
            if copy:
                out._f = self._f.cholesky(A)
            else:
                out._f.cholesky_inplace(A)
        except CholmodNotPositiveDefiniteError as e:
            raise ConstraintError(
                "the system is singular: some part of the mesh has no constraint (add a handle on it)"
            ) from e
        out._A = A
        out._llt = None
        return out

    def _explicit(self):
        """``(Lp, Li, Lx, perm)`` of CHOLMOD's factor as ``L L^T`` (converted from ``L D L^T`` once per factorization)."""
        if self._llt is None:
            L = self._f.L().tocsc()
            L.sort_indices()
            self._llt = (L.indptr.astype(np.int64), L.indices.astype(np.int64), np.ascontiguousarray(L.data, np.float64),
                         np.asarray(self._f.P(), np.int64))
        return self._llt

    def _solve_cholespy(self, B: np.ndarray) -> np.ndarray:
        X = np.empty_like(B)
        self._f.solve(B, X)
        return X

    def solve(self, B) -> np.ndarray:
        """Solve ``A X = B`` for ``B`` of shape ``(n,)`` or ``(n, k)``; returns the same shape."""
        B = np.asarray(B, dtype=np.float64)
        if B.shape[:1] != (self.n,):
            raise UsageError(f"B: expected {self.n} rows, got shape {B.shape}")
        vec = B.ndim == 1
        B2 = np.ascontiguousarray(B.reshape(self.n, -1))
        if self.backend == "cholmod":
            if B2.shape[1] >= NUMBA_SOLVE_COLUMNS and use_numba():
                X = llt_solve(*self._explicit(), B2)
            else:
                X = self._f(B2)
        elif self.backend == "cholespy":
            X = self._solve_cholespy(B2)
        else:
            X = self._f.solve(B2)
        X = np.asarray(X)
        return X.ravel() if vec else X.reshape(B.shape)

    __call__ = solve


def factor_spd(A, backend: str = "auto") -> CholeskyFactor:
    """One-call form of :class:`CholeskyFactor`."""
    return CholeskyFactor(A, backend=backend)
