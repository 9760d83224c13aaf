"""Batched per-frame kernels of the spacetime reconstruction (numba, with numpy paths giving the same numbers).

All work on many frames at once over the CSR one-ring structure ``indptr (n+1,)``,
``indices (nnz,)``, ``w (nnz,)`` of the symmetric weight matrix:

- :func:`local_frames_batch`: :func:`meshseq.geometry.local_frames` of every frame;
- :func:`deltas_batch`: ``Δ_i^t = Fr_i^t exp(l_i^t) Fr_i^t^T`` from quaternion logarithms;
- :func:`rhs_batch`: ``b_i = sum_j w_ij/2 (Δ_i + Δ_j)(v_i - v_j)``, laid out ``(n, B, 3)`` for the solver;
- :func:`covariance_batch`: ``S_i = sum_j w_ij (u_j - u_i)(v_j - v_i)^T``;
- :func:`energy_batch`: eq. (2) energy and its rest normalizer per frame.

``MESHSEQ_NO_NUMBA=1`` forces the numpy paths.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import local_frames
from ..core.jit import HAVE_NUMBA, use_numba
from ..rotations.quaternion import log_to_matrix

__all__ = ["local_frames_batch", "deltas_batch", "propagated_deltas", "propagated_rhs", "propagated_rhs_frames", "rhs_batch", "rows_product", "scatter_solution", "covariance_batch", "energy_batch"]

#: rows of the solution scattered together (:func:`scatter_solution`)
SCATTER_BLOCK = 256

if HAVE_NUMBA:
    import numba as nb

    @nb.njit(cache=True)
    def _normals_into(V, F, N):
        N[:] = 0.0
        for f in range(F.shape[0]):
            a, b, c = F[f, 0], F[f, 1], F[f, 2]
            e1x = V[b, 0] - V[a, 0]; e1y = V[b, 1] - V[a, 1]; e1z = V[b, 2] - V[a, 2]
            e2x = V[c, 0] - V[a, 0]; e2y = V[c, 1] - V[a, 1]; e2z = V[c, 2] - V[a, 2]
            nx = e1y * e2z - e1z * e2y
            ny = e1z * e2x - e1x * e2z
            nz = e1x * e2y - e1y * e2x
            N[a, 0] += nx; N[a, 1] += ny; N[a, 2] += nz
            N[b, 0] += nx; N[b, 1] += ny; N[b, 2] += nz
            N[c, 0] += nx; N[c, 1] += ny; N[c, 2] += nz

    @nb.njit(cache=True, inline="always")
    def _frame_of(V, N, indptr, indices, i):
        """(b1, b2, N) of vertex i as 9 numbers, exactly as geometry.local_frames."""
        nx, ny, nz = N[i, 0], N[i, 1], N[i, 2]
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln > 0:
            nx /= ln; ny /= ln; nz /= ln
        else:
            nx, ny, nz = 0.0, 0.0, 1.0
        j = indices[indptr[i]] if indptr[i + 1] > indptr[i] else i
        ex = V[j, 0] - V[i, 0]; ey = V[j, 1] - V[i, 1]; ez = V[j, 2] - V[i, 2]
        d = ex * nx + ey * ny + ez * nz
        tx = ex - d * nx; ty = ey - d * ny; tz = ez - d * nz
        lt = np.sqrt(tx * tx + ty * ty + tz * tz)
        el = np.sqrt(ex * ex + ey * ey + ez * ez)
        if lt > 1e-8 * max(el, 1e-300):
            tx /= lt; ty /= lt; tz /= lt
        else:
            ax = abs(nx); ay = abs(ny); az = abs(nz)
            px = py = pz = 0.0
            if ax <= ay and ax <= az:
                px = 1.0
            elif ay <= az:
                py = 1.0
            else:
                pz = 1.0
            d = px * nx + py * ny + pz * nz
            tx = px - d * nx; ty = py - d * ny; tz = pz - d * nz
            lt = np.sqrt(tx * tx + ty * ty + tz * tz)
            tx /= lt; ty /= lt; tz /= lt
        bx = ny * tz - nz * ty
        by = nz * tx - nx * tz
        bz = nx * ty - ny * tx
        return tx, ty, tz, bx, by, bz, nx, ny, nz

    @nb.njit(cache=True, inline="always")
    def _exp_log(lx, ly, lz):
        """The unit quaternion (w, x, y, z) whose logarithm is l."""
        a = np.sqrt(lx * lx + ly * ly + lz * lz)
        if a > 1e-12:
            s = np.sin(a) / a
        else:
            s = 1.0 - a * a / 6.0
        w = np.cos(a); x = lx * s; y = ly * s; z = lz * s
        nrm = np.sqrt(w * w + x * x + y * y + z * z)
        w /= nrm; x /= nrm; y /= nrm; z /= nrm
        return w, x, y, z

    @nb.njit(cache=True, inline="always")
    def _delta_into(out, f00, f01, f02, f10, f11, f12, f20, f21, f22, lx, ly, lz):
        """out = Fr exp(l) Fr^T (Fr rows f..), exp of a quaternion logarithm."""
        w, x, y, z = _exp_log(lx, ly, lz)
        q00 = 1 - 2 * (y * y + z * z); q01 = 2 * (x * y - w * z); q02 = 2 * (x * z + w * y)
        q10 = 2 * (x * y + w * z); q11 = 1 - 2 * (x * x + z * z); q12 = 2 * (y * z - w * x)
        q20 = 2 * (x * z - w * y); q21 = 2 * (y * z + w * x); q22 = 1 - 2 * (x * x + y * y)
        m00 = f00 * q00 + f01 * q10 + f02 * q20; m01 = f00 * q01 + f01 * q11 + f02 * q21; m02 = f00 * q02 + f01 * q12 + f02 * q22
        m10 = f10 * q00 + f11 * q10 + f12 * q20; m11 = f10 * q01 + f11 * q11 + f12 * q21; m12 = f10 * q02 + f11 * q12 + f12 * q22
        m20 = f20 * q00 + f21 * q10 + f22 * q20; m21 = f20 * q01 + f21 * q11 + f22 * q21; m22 = f20 * q02 + f21 * q12 + f22 * q22
        out[0, 0] = m00 * f00 + m01 * f01 + m02 * f02
        out[0, 1] = m00 * f10 + m01 * f11 + m02 * f12
        out[0, 2] = m00 * f20 + m01 * f21 + m02 * f22
        out[1, 0] = m10 * f00 + m11 * f01 + m12 * f02
        out[1, 1] = m10 * f10 + m11 * f11 + m12 * f12
        out[1, 2] = m10 * f20 + m11 * f21 + m12 * f22
        out[2, 0] = m20 * f00 + m21 * f01 + m22 * f02
        out[2, 1] = m20 * f10 + m21 * f11 + m22 * f12
        out[2, 2] = m20 * f20 + m21 * f21 + m22 * f22

    @nb.njit(cache=True, inline="always")
    def _propagated_delta_into(out, V, N, indptr, indices, C, keyvals, t, i):
        """out = Δ_i of frame t: the keyframe logarithms interpolated with C[t], in vertex i's frame.

        ``Fr exp(l) Fr^T`` is the rotation by the same angle about the axis ``Fr l`` (``Fr`` orthonormal), so
        the quaternion's vector part is turned into world space and made a matrix once (equal to the two
        3x3 products of :func:`_delta_into` up to round-off)."""
        lx = ly = lz = 0.0
        for k in range(C.shape[1]):
            c = C[t, k]
            if c != 0.0:
                lx += c * keyvals[k, i, 0]; ly += c * keyvals[k, i, 1]; lz += c * keyvals[k, i, 2]
        tx, ty, tz, bx, by, bz, nx, ny, nz = _frame_of(V, N, indptr, indices, i)
        w, x, y, z = _exp_log(lx, ly, lz)
        qx = tx * x + bx * y + nx * z
        qy = ty * x + by * y + ny * z
        qz = tz * x + bz * y + nz * z
        out[0, 0] = 1 - 2 * (qy * qy + qz * qz); out[0, 1] = 2 * (qx * qy - w * qz); out[0, 2] = 2 * (qx * qz + w * qy)
        out[1, 0] = 2 * (qx * qy + w * qz); out[1, 1] = 1 - 2 * (qx * qx + qz * qz); out[1, 2] = 2 * (qy * qz - w * qx)
        out[2, 0] = 2 * (qx * qz - w * qy); out[2, 1] = 2 * (qy * qz + w * qx); out[2, 2] = 1 - 2 * (qx * qx + qy * qy)

    @nb.njit(cache=True, inline="always")
    def _rhs_row(indptr, indices, w, V, D, i):
        """Row i of the right-hand side, ``sum_j w_ij/2 (D_i + D_j)(v_i - v_j)``, as three numbers, summed as
        ``½ (D_i sum_j w_ij e_ij + sum_j w_ij D_j e_ij)`` (``e_ij = v_i - v_j``; D_i applied once)."""
        sx = sy = sz = 0.0
        bx = by = bz = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            h = w[k]
            ex = h * (V[i, 0] - V[j, 0]); ey = h * (V[i, 1] - V[j, 1]); ez = h * (V[i, 2] - V[j, 2])
            sx += ex; sy += ey; sz += ez
            bx += D[j, 0, 0] * ex + D[j, 0, 1] * ey + D[j, 0, 2] * ez
            by += D[j, 1, 0] * ex + D[j, 1, 1] * ey + D[j, 1, 2] * ez
            bz += D[j, 2, 0] * ex + D[j, 2, 1] * ey + D[j, 2, 2] * ez
        bx += D[i, 0, 0] * sx + D[i, 0, 1] * sy + D[i, 0, 2] * sz
        by += D[i, 1, 0] * sx + D[i, 1, 1] * sy + D[i, 1, 2] * sz
        bz += D[i, 2, 0] * sx + D[i, 2, 1] * sy + D[i, 2, 2] * sz
        return 0.5 * bx, 0.5 * by, 0.5 * bz

    @nb.njit(cache=True)
    def _frames_nb(Vs, F, indptr, indices, out):
        B, n = Vs.shape[0], Vs.shape[1]
        for t in range(B):
            V = Vs[t]
            N = np.empty((n, 3))
            _normals_into(V, F, N)
            for i in range(n):
                tx, ty, tz, bx, by, bz, nx, ny, nz = _frame_of(V, N, indptr, indices, i)
                out[t, i, 0, 0] = tx; out[t, i, 0, 1] = bx; out[t, i, 0, 2] = nx
                out[t, i, 1, 0] = ty; out[t, i, 1, 1] = by; out[t, i, 1, 2] = ny
                out[t, i, 2, 0] = tz; out[t, i, 2, 1] = bz; out[t, i, 2, 2] = nz

    @nb.njit(cache=True)
    def _deltas_nb(Fr, logs, out):
        B, n = logs.shape[0], logs.shape[1]
        for t in range(B):
            for i in range(n):
                _delta_into(out[t, i], Fr[t, i, 0, 0], Fr[t, i, 0, 1], Fr[t, i, 0, 2], Fr[t, i, 1, 0], Fr[t, i, 1, 1],
                            Fr[t, i, 1, 2], Fr[t, i, 2, 0], Fr[t, i, 2, 1], Fr[t, i, 2, 2],
                            logs[t, i, 0], logs[t, i, 1], logs[t, i, 2])

    @nb.njit(cache=True)
    def _propagated_nb(Vs, F, indptr, indices, C, keyvals, out):
        B, n = Vs.shape[0], Vs.shape[1]
        for t in range(B):
            V = Vs[t]
            N = np.empty((n, 3))
            _normals_into(V, F, N)
            for i in range(n):
                _propagated_delta_into(out[t, i], V, N, indptr, indices, C, keyvals, t, i)

    @nb.njit(cache=True, parallel=True, fastmath=True)
    def _propagated_rhs_w_nb(Vs, F, indptr, indices, ws, C, keyvals, rows, out):
        """Per frame (frames in parallel): Δ of every vertex into a per-frame scratch (stays in cache), then
        the right-hand side rows of the vertices ``rows`` with that frame's weights ``ws[t]`` (``ws (B, nnz)``;
        a broadcast row when all frames share them) into ``out (rows.size, B, 3)``."""
        B, n = Vs.shape[0], Vs.shape[1]
        for t in nb.prange(B):
            V = Vs[t]
            w = ws[t]
            N = np.empty((n, 3))
            D = np.empty((n, 3, 3))
            _normals_into(V, F, N)
            for i in range(n):
                _propagated_delta_into(D[i], V, N, indptr, indices, C, keyvals, t, i)
            for r in range(rows.size):
                out[r, t, 0], out[r, t, 1], out[r, t, 2] = _rhs_row(indptr, indices, w, V, D, rows[r])

    @nb.njit(cache=True)
    def _scatter_nb(X, rows, Uc, crow, out):
        """out[t, rows[r]] = X[r, 3t:3t+3] and out[t, crow[c]] = Uc[t, c], in blocks of rows: a block of X
        stays in cache while every frame takes its part (serial: on these 2 shared cores a parallel
        version ran 5x slower, each thread's strided reads of X missing the cache)."""
        B = out.shape[0]
        nr = rows.size
        for lo in range(0, nr, SCATTER_BLOCK):
            hi = min(nr, lo + SCATTER_BLOCK)
            for t in range(B):
                for r in range(lo, hi):
                    i = rows[r]
                    out[t, i, 0] = X[r, 3 * t]; out[t, i, 1] = X[r, 3 * t + 1]; out[t, i, 2] = X[r, 3 * t + 2]
        for t in range(B):
            for c in range(crow.size):
                i = crow[c]
                out[t, i, 0] = Uc[t, c, 0]; out[t, i, 1] = Uc[t, c, 1]; out[t, i, 2] = Uc[t, c, 2]

    @nb.njit(cache=True, fastmath={"contract", "reassoc"})
    def _rows_product_nb(MT, X, rows, out):
        """out = MT.T @ X[rows] (serial), four rows of X at a time added to every row of out."""
        out[:] = 0.0
        p, q = out.shape
        n = rows.size
        r = 0
        while r + 4 <= n:
            j0, j1, j2, j3 = rows[r], rows[r + 1], rows[r + 2], rows[r + 3]
            for a in range(p):
                m0, m1, m2, m3 = MT[r, a], MT[r + 1, a], MT[r + 2, a], MT[r + 3, a]
                for c in range(q):
                    out[a, c] += m0 * X[j0, c] + m1 * X[j1, c] + m2 * X[j2, c] + m3 * X[j3, c]
            r += 4
        while r < n:
            j = rows[r]
            for a in range(p):
                m = MT[r, a]
                for c in range(q):
                    out[a, c] += m * X[j, c]
            r += 1

    @nb.njit(cache=True)
    def _rhs_nb(indptr, indices, w, Vs, D, out):
        B, n = Vs.shape[0], Vs.shape[1]
        for t in range(B):
            V = Vs[t]
            Dt = D[t]
            for i in range(n):
                out[i, t, 0], out[i, t, 1], out[i, t, 2] = _rhs_row(indptr, indices, w, V, Dt, i)

    @nb.njit(cache=True)
    def _cov_nb(indptr, indices, w, Vs, Us, out):
        B, n = Vs.shape[0], Vs.shape[1]
        for t in range(B):
            V = Vs[t]
            U = Us[t]
            for i in range(n):
                s00 = s01 = s02 = s10 = s11 = s12 = s20 = s21 = s22 = 0.0
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    wk = w[k]
                    dx = wk * (U[j, 0] - U[i, 0]); dy = wk * (U[j, 1] - U[i, 1]); dz = wk * (U[j, 2] - U[i, 2])
                    ex = V[j, 0] - V[i, 0]; ey = V[j, 1] - V[i, 1]; ez = V[j, 2] - V[i, 2]
                    s00 += dx * ex; s01 += dx * ey; s02 += dx * ez
                    s10 += dy * ex; s11 += dy * ey; s12 += dy * ez
                    s20 += dz * ex; s21 += dz * ey; s22 += dz * ez
                out[t, i, 0, 0] = s00; out[t, i, 0, 1] = s01; out[t, i, 0, 2] = s02
                out[t, i, 1, 0] = s10; out[t, i, 1, 1] = s11; out[t, i, 1, 2] = s12
                out[t, i, 2, 0] = s20; out[t, i, 2, 1] = s21; out[t, i, 2, 2] = s22

    @nb.njit(cache=True)
    def _energy_nb(indptr, indices, w, Vs, Us, R, out, rest):
        B, n = Vs.shape[0], Vs.shape[1]
        for t in range(B):
            V = Vs[t]
            U = Us[t]
            acc = 0.0
            racc = 0.0
            for i in range(n):
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    ex = V[j, 0] - V[i, 0]; ey = V[j, 1] - V[i, 1]; ez = V[j, 2] - V[i, 2]
                    rx = U[j, 0] - U[i, 0] - (R[t, i, 0, 0] * ex + R[t, i, 0, 1] * ey + R[t, i, 0, 2] * ez)
                    ry = U[j, 1] - U[i, 1] - (R[t, i, 1, 0] * ex + R[t, i, 1, 1] * ey + R[t, i, 1, 2] * ez)
                    rz = U[j, 2] - U[i, 2] - (R[t, i, 2, 0] * ex + R[t, i, 2, 1] * ey + R[t, i, 2, 2] * ez)
                    acc += w[k] * (rx * rx + ry * ry + rz * rz)
                    racc += w[k] * (ex * ex + ey * ey + ez * ez)
            out[t] = acc
            rest[t] = racc


def local_frames_batch(Vs: np.ndarray, F: np.ndarray, rings) -> np.ndarray:
    """``(B, n, 3) -> (B, n, 3, 3)``: :func:`meshseq.geometry.local_frames` of each frame."""
    indptr, indices = rings
    if use_numba():
        out = np.empty(Vs.shape + (3,))
        _frames_nb(np.ascontiguousarray(Vs), F, indptr, indices, out)
        return out
    return np.stack([local_frames(V, F, rings) for V in Vs])


def deltas_batch(Fr: np.ndarray, logs: np.ndarray) -> np.ndarray:
    """``Δ = Fr exp(logs) Fr^T``: frames ``(B, n, 3, 3)``, logs ``(B, n, 3)`` -> ``(B, n, 3, 3)``."""
    if use_numba():
        out = np.empty(Fr.shape)
        _deltas_nb(np.ascontiguousarray(Fr), np.ascontiguousarray(logs), out)
        return out
    return Fr @ log_to_matrix(logs) @ np.swapaxes(Fr, -1, -2)


def propagated_deltas(Vs: np.ndarray, F: np.ndarray, rings, C: np.ndarray, keyvals: np.ndarray) -> np.ndarray:
    """``Δ_i^t = Fr_i^t exp(sum_k C[t, k] keyvals[k, i]) Fr_i^t^T`` for frames ``Vs (B, n, 3)``.

    Fuses :func:`local_frames_batch`, the interpolation of the keyframe logarithms ``keyvals (K, n, 3)``
    with coefficients ``C (B, K)`` and :func:`deltas_batch`.
    """
    B, n = Vs.shape[:2]
    K = C.shape[1]
    if use_numba():
        out = np.empty((B, n, 3, 3))
        _propagated_nb(np.ascontiguousarray(Vs), F, rings[0], rings[1], np.ascontiguousarray(C, dtype=np.float64),
                       np.ascontiguousarray(keyvals.reshape(K, n, 3)), out)
        return out
    vals = (C @ keyvals.reshape(K, -1)).reshape(B, n, 3)
    return deltas_batch(local_frames_batch(Vs, F, rings), vals)


def propagated_rhs(W: sp.csr_matrix, Vs: np.ndarray, F: np.ndarray, rings, C: np.ndarray,
                   keyvals: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """``rhs_batch(W, Vs, propagated_deltas(Vs, F, rings, C, keyvals))[rows]`` without the ``(B, n, 3, 3)``
    array (numba: frames in parallel, only the rows asked for).

    ``W`` must have the one-ring pattern of ``rings``.  Returns ``(n, B, 3)`` (``(rows.size, B, 3)``).
    """
    B, n = Vs.shape[:2]
    K = C.shape[1]
    if use_numba():
        ip, ind, w = _csr(W)
        rows = np.arange(n, dtype=np.int64) if rows is None else np.asarray(rows, dtype=np.int64)
        out = np.empty((rows.size, B, 3))
        _propagated_rhs_w_nb(np.ascontiguousarray(Vs), F, ip, ind, np.broadcast_to(w, (B, w.size)),
                             np.ascontiguousarray(C, dtype=np.float64), np.ascontiguousarray(keyvals.reshape(K, n, 3)),
                             rows, out)
        return out
    b = rhs_batch(W, Vs, propagated_deltas(Vs, F, rings, C, keyvals))
    return b if rows is None else b[rows]


def propagated_rhs_frames(ws: np.ndarray, Vs: np.ndarray, F: np.ndarray, rings, C: np.ndarray,
                          keyvals: np.ndarray) -> np.ndarray:
    """:func:`propagated_rhs` with each frame's own weights: ``ws (B, nnz)`` are CSR data arrays on the
    one-ring pattern ``rings`` (cotan weights of every frame).  Returns ``(n, B, 3)``."""
    B, n = Vs.shape[:2]
    K = C.shape[1]
    indptr, indices = rings
    if use_numba():
        out = np.empty((n, B, 3))
        _propagated_rhs_w_nb(np.ascontiguousarray(Vs), F, indptr, indices, np.ascontiguousarray(ws, dtype=np.float64),
                             np.ascontiguousarray(C, dtype=np.float64), np.ascontiguousarray(keyvals.reshape(K, n, 3)),
                             np.arange(n, dtype=np.int64), out)
        return out
    D = propagated_deltas(Vs, F, rings, C, keyvals)
    out = np.empty((n, B, 3))
    for t in range(B):
        W = sp.csr_matrix((ws[t], indices, indptr), shape=(n, n))
        out[:, t] = rhs_batch(W, Vs[t : t + 1], D[t : t + 1])[:, 0]
    return out


def scatter_solution(X: np.ndarray, rows: np.ndarray, Uc: np.ndarray, crow: np.ndarray, n: int) -> np.ndarray:
    """Positions ``(B, n, 3)`` from solved columns ``X (rows.size, 3B)`` (frame ``t`` in columns ``3t..3t+2``)
    at the vertices ``rows`` and the fixed positions ``Uc (B, crow.size, 3)`` at ``crow``."""
    B = Uc.shape[0]
    U = np.empty((B, n, 3))
    if use_numba():
        _scatter_nb(np.ascontiguousarray(X), np.asarray(rows, dtype=np.int64), np.ascontiguousarray(Uc),
                    np.asarray(crow, dtype=np.int64), U)
        return U
    U[:, crow] = Uc
    U[:, rows] = np.moveaxis(X.reshape(rows.size, B, 3), 1, 0)
    return U


def rows_product(MT: np.ndarray, X: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``MT.T @ X[rows]`` for a narrow dense ``MT (rows.size, p)`` and a tall ``X (n, q)``, without gathering
    ``X[rows]``.  Numba: one serial pass over those rows, as fast as single-threaded OpenBLAS; OpenBLAS's
    own threads made the same product 5-20x slower on the 2 shared cores here (measured: 900 ms against
    37 ms single-threaded for the horse's 62 x 7,415 x 96)."""
    if use_numba():
        out = np.empty((MT.shape[1], X.shape[1]))
        _rows_product_nb(np.ascontiguousarray(MT), np.ascontiguousarray(X), np.asarray(rows, dtype=np.int64), out)
        return out
    return MT.T @ X[rows]


def _csr(W):
    return W.indptr.astype(np.int64), W.indices.astype(np.int64), np.ascontiguousarray(W.data, dtype=np.float64)


def rhs_batch(W: sp.csr_matrix, Vs: np.ndarray, D: np.ndarray) -> np.ndarray:
    """``b_i = sum_j w_ij/2 (D_i + D_j)(v_i - v_j)`` for ``B`` frames, returned as ``(n, B, 3)``."""
    B, n = Vs.shape[:2]
    if use_numba():
        out = np.empty((n, B, 3))
        _rhs_nb(*_csr(W), np.ascontiguousarray(Vs), np.ascontiguousarray(D), out)
        return out
    d = np.asarray(W.sum(axis=1)).ravel()
    L = sp.diags(d) - W
    cols = lambda X: np.ascontiguousarray(np.moveaxis(X, 0, 1)).reshape(n, -1)
    LV = np.moveaxis((L @ cols(Vs)).reshape(n, B, 3), 1, 0)
    WD = np.moveaxis((W @ cols(D)).reshape(n, B, 3, 3), 1, 0)
    DV = np.einsum("bnij,bnj->bni", D, Vs)
    WDV = np.moveaxis((W @ cols(DV)).reshape(n, B, 3), 1, 0)
    b = 0.5 * (np.einsum("bnij,bnj->bni", D, LV) + np.einsum("bnij,bnj->bni", WD, Vs) - WDV)
    return np.ascontiguousarray(np.moveaxis(b, 0, 1))


def covariance_batch(W: sp.csr_matrix, Vs: np.ndarray, Us: np.ndarray) -> np.ndarray:
    """``S_i = sum_j w_ij (u_j - u_i)(v_j - v_i)^T`` for ``B`` frames, ``(B, n, 3, 3)``."""
    B, n = Vs.shape[:2]
    if use_numba():
        out = np.empty((B, n, 3, 3))
        _cov_nb(*_csr(W), np.ascontiguousarray(Vs), np.ascontiguousarray(Us), out)
        return out
    d = np.asarray(W.sum(axis=1)).ravel()
    cols = lambda X: np.ascontiguousarray(np.moveaxis(X, 0, 1)).reshape(n, -1)
    back = lambda Y, tail: np.moveaxis(Y.reshape((n, B) + tail), 1, 0)
    UV = np.einsum("bni,bnj->bnij", Us, Vs)
    WUV = back(W @ cols(UV), (3, 3))
    WU = back(W @ cols(Us), (3,))
    WV = back(W @ cols(Vs), (3,))
    return WUV - np.einsum("bni,bnj->bnij", WU, Vs) - np.einsum("bni,bnj->bnij", Us, WV) + d[None, :, None, None] * UV


def energy_batch(W: sp.csr_matrix, Vs: np.ndarray, Us: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2) energy ``sum_i sum_j w_ij ||(u_j-u_i) - R_i(v_j-v_i)||^2`` and ``sum w ||v_j-v_i||^2`` per frame."""
    B = Vs.shape[0]
    if use_numba():
        e = np.empty(B)
        r = np.empty(B)
        _energy_nb(*_csr(W), np.ascontiguousarray(Vs), np.ascontiguousarray(Us), np.ascontiguousarray(R), e, r)
        return e, r
    Wc = W.tocoo()
    i, j, w = Wc.row, Wc.col, Wc.data
    ev = Vs[:, j] - Vs[:, i]
    res = (Us[:, j] - Us[:, i]) - np.einsum("tkac,tkc->tka", R[:, i], ev)
    return np.einsum("k,tka,tka->t", w, res, res), np.einsum("k,tka,tka->t", w, ev, ev)
