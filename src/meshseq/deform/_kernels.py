"""Per-vertex kernels of the ARAP energy over a CSR one-ring structure (numba + numpy paths).

All take the CSR arrays ``indptr (n+1,)``, ``indices (nnz,)``, ``w (nnz,)`` of the symmetric weight
matrix and the rest edges ``E (nnz, 3)``, ``E[k] = v_j - v_i`` for the directed edge ``k = (i -> j)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.jit import HAVE_NUMBA, use_numba

__all__ = ["covariance", "energy_terms", "rhs", "energy_rhs"]

if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True)
    def _cov_nb(indptr, indices, w, U, E, S, tie):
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
            if tie > 0.0:
                t = tie * np.sqrt(s00 * s00 + s01 * s01 + s02 * s02 + s10 * s10 + s11 * s11 + s12 * s12
                                  + s20 * s20 + s21 * s21 + s22 * s22)
                s00 += t; s11 += t; s22 += t
            S[i, 0, 0] = s00; S[i, 0, 1] = s01; S[i, 0, 2] = s02
            S[i, 1, 0] = s10; S[i, 1, 1] = s11; S[i, 1, 2] = s12
            S[i, 2, 0] = s20; S[i, 2, 1] = s21; S[i, 2, 2] = s22

    @nb.njit(cache=True)
    def _energy_nb(indptr, indices, w, U, R, E, out):
        n = indptr.shape[0] - 1
        for i in range(n):
            acc = 0.0
            ux = U[i, 0]; uy = U[i, 1]; uz = U[i, 2]
            r00 = R[i, 0, 0]; r01 = R[i, 0, 1]; r02 = R[i, 0, 2]
            r10 = R[i, 1, 0]; r11 = R[i, 1, 1]; r12 = R[i, 1, 2]
            r20 = R[i, 2, 0]; r21 = R[i, 2, 1]; r22 = R[i, 2, 2]
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                ex = E[k, 0]; ey = E[k, 1]; ez = E[k, 2]
                rx = U[j, 0] - ux - (r00 * ex + r01 * ey + r02 * ez)
                ry = U[j, 1] - uy - (r10 * ex + r11 * ey + r12 * ez)
                rz = U[j, 2] - uz - (r20 * ex + r21 * ey + r22 * ez)
                acc += w[k] * (rx * rx + ry * ry + rz * rz)
            out[i] = acc

    # _energy_rhs_nb repeats _energy_nb's loop on purpose: it is the fused ALS step (energy of the
    # current iterate and the next right-hand side in one pass over the edges, R_i e_ij computed once
    # for both).  Calling _energy_nb then _rhs_nb would read every edge twice.
    @nb.njit(cache=True)
    def _energy_rhs_nb(indptr, indices, w, U, R, E, b):
        n = indptr.shape[0] - 1
        total = 0.0
        for i in range(n):
            acc = 0.0
            ux = U[i, 0]; uy = U[i, 1]; uz = U[i, 2]
            r00 = R[i, 0, 0]; r01 = R[i, 0, 1]; r02 = R[i, 0, 2]
            r10 = R[i, 1, 0]; r11 = R[i, 1, 1]; r12 = R[i, 1, 2]
            r20 = R[i, 2, 0]; r21 = R[i, 2, 1]; r22 = R[i, 2, 2]
            bx = by = bz = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                wk = w[k]
                ex = E[k, 0]; ey = E[k, 1]; ez = E[k, 2]
                ax = r00 * ex + r01 * ey + r02 * ez
                ay = r10 * ex + r11 * ey + r12 * ez
                az = r20 * ex + r21 * ey + r22 * ez
                rx = U[j, 0] - ux - ax
                ry = U[j, 1] - uy - ay
                rz = U[j, 2] - uz - az
                acc += wk * (rx * rx + ry * ry + rz * rz)
                h = -0.5 * wk
                bx += h * (ax + R[j, 0, 0] * ex + R[j, 0, 1] * ey + R[j, 0, 2] * ez)
                by += h * (ay + R[j, 1, 0] * ex + R[j, 1, 1] * ey + R[j, 1, 2] * ez)
                bz += h * (az + R[j, 2, 0] * ex + R[j, 2, 1] * ey + R[j, 2, 2] * ez)
            b[i, 0] = bx; b[i, 1] = by; b[i, 2] = bz
            total += acc
        return total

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


def covariance(indptr, indices, w, U, E, tie: float = 0.0) -> np.ndarray:
    """``S_i = sum_j w_ij (u_j - u_i) E_ij^T (+ tie * ||S_i||_F * I)``; returns (n, 3, 3)."""
    n = indptr.shape[0] - 1
    if use_numba():
        S = np.empty((n, 3, 3))
        _cov_nb(indptr, indices, w, U, E, S, float(tie))
        return S
    rows = np.repeat(np.arange(n), np.diff(indptr))
    D = U[indices] - U[rows]
    P = (D[:, :, None] * E[:, None, :]).reshape(-1, 9)
    S = np.asarray(_rowsum(indptr, w, n) @ P).reshape(n, 3, 3)
    if tie > 0.0:
        t = tie * np.sqrt(np.einsum("nij,nij->n", S, S))
        idx = np.arange(3)
        S[:, idx, idx] += t[:, None]
    return S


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


def energy_rhs(indptr, indices, w, U, R, E) -> tuple[float, np.ndarray]:
    """``(sum of energy_terms, rhs)`` in one pass over the edges."""
    n = indptr.shape[0] - 1
    if use_numba():
        b = np.empty((n, 3))
        e = _energy_rhs_nb(indptr, indices, w, U, R, E, b)
        return float(e), b
    return float(np.sum(energy_terms(indptr, indices, w, U, R, E))), rhs(indptr, indices, w, R, E)
