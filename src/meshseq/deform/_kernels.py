"""Per-vertex kernels of the ARAP energy over a CSR one-ring structure (numba + numpy paths).

All take the CSR arrays ``indptr (n+1,)``, ``indices (nnz,)``, ``w (nnz,)`` of the symmetric weight
matrix and the rest edges ``E (nnz, 3)``, ``E[k] = v_j - v_i`` for the directed edge ``k = (i -> j)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..rotations.fit import HAVE_NUMBA, use_numba

__all__ = ["covariance", "energy_terms", "rhs"]

if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True)
    def _cov_nb(indptr, indices, w, U, E, S):
        n = indptr.shape[0] - 1
        for i in range(n):
            s00 = s01 = s02 = s10 = s11 = s12 = s20 = s21 = s22 = 0.0
            ux = U[i, 0]; uy = U[i, 1]; uz = U[i, 2]
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                wk = w[k]
                dx = wk * (U[j, 0] - ux); dy = wk * (U[j, 1] - uy); dz = wk * (U[j, 2] - uz)
                ex = E[k, 0]; ey = E[k, 1]; ez = E[k, 2]
                s00 += dx * ex; s01 += dx * ey; s02 += dx * ez
                s10 += dy * ex; s11 += dy * ey; s12 += dy * ez
                s20 += dz * ex; s21 += dz * ey; s22 += dz * ez
            S[i, 0, 0] = s00; S[i, 0, 1] = s01; S[i, 0, 2] = s02
            S[i, 1, 0] = s10; S[i, 1, 1] = s11; S[i, 1, 2] = s12
            S[i, 2, 0] = s20; S[i, 2, 1] = s21; S[i, 2, 2] = s22

    @nb.njit(cache=True)
    def _energy_nb(indptr, indices, w, U, R, E, out):
        n = indptr.shape[0] - 1
        for i in range(n):
            acc = 0.0
            ux = U[i, 0]; uy = U[i, 1]; uz = U[i, 2]
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                ex = E[k, 0]; ey = E[k, 1]; ez = E[k, 2]
                rx = U[j, 0] - ux - (R[i, 0, 0] * ex + R[i, 0, 1] * ey + R[i, 0, 2] * ez)
                ry = U[j, 1] - uy - (R[i, 1, 0] * ex + R[i, 1, 1] * ey + R[i, 1, 2] * ez)
                rz = U[j, 2] - uz - (R[i, 2, 0] * ex + R[i, 2, 1] * ey + R[i, 2, 2] * ez)
                acc += w[k] * (rx * rx + ry * ry + rz * rz)
            out[i] = acc

    @nb.njit(cache=True)
    def _rhs_nb(indptr, indices, w, R, E, b):
        n = indptr.shape[0] - 1
        for i in range(n):
            bx = by = bz = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                h = -0.5 * w[k]
                ex = E[k, 0]; ey = E[k, 1]; ez = E[k, 2]
                bx += h * ((R[i, 0, 0] + R[j, 0, 0]) * ex + (R[i, 0, 1] + R[j, 0, 1]) * ey + (R[i, 0, 2] + R[j, 0, 2]) * ez)
                by += h * ((R[i, 1, 0] + R[j, 1, 0]) * ex + (R[i, 1, 1] + R[j, 1, 1]) * ey + (R[i, 1, 2] + R[j, 1, 2]) * ez)
                bz += h * ((R[i, 2, 0] + R[j, 2, 0]) * ex + (R[i, 2, 1] + R[j, 2, 1]) * ey + (R[i, 2, 2] + R[j, 2, 2]) * ez)
            b[i, 0] = bx; b[i, 1] = by; b[i, 2] = bz


def _rowsum(indptr, w, n):
    nnz = w.shape[0]
    return sp.csr_matrix((w, np.arange(nnz), indptr), shape=(n, nnz))


def covariance(indptr, indices, w, U, E) -> np.ndarray:
    """``S_i = sum_j w_ij (u_j - u_i) E_ij^T``; returns (n, 3, 3)."""
    n = indptr.shape[0] - 1
    if use_numba():
        S = np.empty((n, 3, 3))
        _cov_nb(indptr, indices, w, U, E, S)
        return S
    rows = np.repeat(np.arange(n), np.diff(indptr))
    D = U[indices] - U[rows]
    P = (D[:, :, None] * E[:, None, :]).reshape(-1, 9)
    return np.asarray(_rowsum(indptr, w, n) @ P).reshape(n, 3, 3)


def energy_terms(indptr, indices, w, U, R, E) -> np.ndarray:
    """Per-vertex energy ``sum_j w_ij ||(u_j - u_i) - R_i E_ij||^2``; returns (n,)."""
    n = indptr.shape[0] - 1
    if use_numba():
        out = np.empty(n)
        _energy_nb(indptr, indices, w, U, R, E, out)
        return out
    rows = np.repeat(np.arange(n), np.diff(indptr))
    res = U[indices] - U[rows] - np.einsum("kab,kb->ka", R[rows], E)
    return np.asarray(_rowsum(indptr, w, n) @ np.einsum("ka,ka->k", res, res)).ravel()


def rhs(indptr, indices, w, R, E) -> np.ndarray:
    """Global-step right-hand side ``b_i = 1/2 sum_j w_ij (R_i + R_j)(v_i - v_j)``; returns (n, 3)."""
    n = indptr.shape[0] - 1
    if use_numba():
        b = np.empty((n, 3))
        _rhs_nb(indptr, indices, w, R, E, b)
        return b
    rows = np.repeat(np.arange(n), np.diff(indptr))
    t = np.einsum("kab,kb->ka", R[rows] + R[indices], E)
    return -0.5 * np.asarray(_rowsum(indptr, w, n) @ t)
