"""Best rotation per vertex from a 3×3 covariance: ``R_i = argmax tr(R^T S_i)`` over proper rotations.

Two paths giving the same numbers (to round-off) for non-degenerate ``S``:

- numba: Horn's quaternion method — the top eigenvalue of the 4×4 symmetric Horn matrix by Newton's
  method on its characteristic quartic and the eigenvector from the adjugate (QCP, Theobald 2005),
  with cyclic Jacobi sweeps where the top eigenvalue is nearly repeated (a unit quaternion is always
  a proper rotation, never a reflection);
- numpy: batched SVD ``S = U Σ V^T`` with the determinant fix ``R = U diag(1, 1, det(U V^T)) V^T``.

``MESHSEQ_NO_NUMBA=1`` (read at call time) forces the numpy path.  A zero covariance (a vertex in no
edge) gives the identity on both paths.

Examples
--------
>>> import numpy as np
>>> R = fit_rotations(np.eye(3)[None])
>>> np.allclose(R[0], np.eye(3))
True
"""

from __future__ import annotations

import numpy as np

from ..core.errors import UsageError
from ..core.jit import HAVE_NUMBA, use_numba
from ..core.jit import nb as _nb

__all__ = ["fit_rotations", "use_numba", "HAVE_NUMBA"]

#: the fast (QCP) path is used when the product of the three gaps below Horn's top eigenvalue exceeds
#: this times ||S||^3; otherwise (nearly repeated top eigenvalue) the Jacobi path decides
QCP_SEPARATION = 1e-6


def _fit_numpy(S: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(S)
    d = np.linalg.det(U @ Vt)
    U = U.copy()
    U[:, :, 2] *= d[:, None]
    R = U @ Vt
    zero = np.einsum("nij,nij->n", S, S) == 0.0
    if np.any(zero):
        R[zero] = np.eye(3)
    return R


if HAVE_NUMBA:

    @_nb.njit(cache=True, fastmath=False, inline="always")
    def _quat_to_matrix_into(w, x, y, z, out):
        """out = the rotation of the quaternion (w, x, y, z), normalized here (any non-zero norm)."""
        nrm = np.sqrt(w * w + x * x + y * y + z * z)
        w /= nrm; x /= nrm; y /= nrm; z /= nrm
        out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
        out[0, 1] = 2.0 * (x * y - w * z)
        out[0, 2] = 2.0 * (x * z + w * y)
        out[1, 0] = 2.0 * (x * y + w * z)
        out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
        out[1, 2] = 2.0 * (y * z - w * x)
        out[2, 0] = 2.0 * (x * z - w * y)
        out[2, 1] = 2.0 * (y * z + w * x)
        out[2, 2] = 1.0 - 2.0 * (x * x + y * y)

    @_nb.njit(cache=True, fastmath=False, inline="always")
    def _horn_one(S, out, A, V):
        # Horn matrix for maximizing tr(R^T S), S = sum deformed x rest^T; M = S^T in Horn's notation
        sxx = S[0, 0]; sxy = S[1, 0]; sxz = S[2, 0]
        syx = S[0, 1]; syy = S[1, 1]; syz = S[2, 1]
        szx = S[0, 2]; szy = S[1, 2]; szz = S[2, 2]
        A[0, 0] = sxx + syy + szz
        A[0, 1] = syz - szy
        A[0, 2] = szx - sxz
        A[0, 3] = sxy - syx
        A[1, 1] = sxx - syy - szz
        A[1, 2] = sxy + syx
        A[1, 3] = szx + sxz
        A[2, 2] = -sxx + syy - szz
        A[2, 3] = syz + szy
        A[3, 3] = -sxx - syy + szz
        for p in range(4):
            for q in range(p):
                A[p, q] = A[q, p]
        for p in range(4):
            for q in range(4):
                V[p, q] = 1.0 if p == q else 0.0
        scale = 0.0
        for p in range(4):
            for q in range(4):
                scale += A[p, q] * A[p, q]
        if scale > 0.0:
            for sweep in range(50):
                off = 0.0
                for p in range(4):
                    for q in range(p + 1, 4):
                        off += A[p, q] * A[p, q]
                if off <= 1e-32 * scale:
                    break
                for p in range(3):
                    for q in range(p + 1, 4):
                        apq = A[p, q]
                        if apq == 0.0:
                            continue
                        theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                        if theta >= 0.0:
                            t = 1.0 / (theta + np.sqrt(theta * theta + 1.0))
                        else:
                            t = -1.0 / (-theta + np.sqrt(theta * theta + 1.0))
                        c = 1.0 / np.sqrt(t * t + 1.0)
                        s = t * c
                        for k in range(4):
                            akp = A[k, p]
                            akq = A[k, q]
                            A[k, p] = c * akp - s * akq
                            A[k, q] = s * akp + c * akq
                        for k in range(4):
                            apk = A[p, k]
                            aqk = A[q, k]
                            A[p, k] = c * apk - s * aqk
                            A[q, k] = s * apk + c * aqk
                        for k in range(4):
                            vkp = V[k, p]
                            vkq = V[k, q]
                            V[k, p] = c * vkp - s * vkq
                            V[k, q] = s * vkp + c * vkq
        best = 0
        for p in range(1, 4):
            if A[p, p] > A[best, best]:
                best = p
        _quat_to_matrix_into(V[0, best], V[1, best], V[2, best], V[3, best], out)

    @_nb.njit(cache=True, inline="always")
    def _det3(a, b, c, d, e, f, g, h, i):
        return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)

    @_nb.njit(cache=True, inline="always")
    def _horn_quartic(S):
        """Horn's quaternion matrix ``N`` of ``S`` (its 10 distinct entries), ``f2 = ||S||_F^2``, and its top
        eigenvalue ``lam`` by Newton from above on the characteristic quartic (Theobald 2005), with the
        quartic's slope ``dp`` there (``dp <= 0`` or ``f2 == 0``: no simple root found).  Shared by the
        rotation fit (:func:`_qcp_one`) and the report's ring residual (``spacetime.quality._horn_top``)."""
        sxx = S[0, 0]; sxy = S[1, 0]; sxz = S[2, 0]
        syx = S[0, 1]; syy = S[1, 1]; syz = S[2, 1]
        szx = S[0, 2]; szy = S[1, 2]; szz = S[2, 2]
        n00 = sxx + syy + szz; n01 = syz - szy; n02 = szx - sxz; n03 = sxy - syx
        n11 = sxx - syy - szz; n12 = sxy + syx; n13 = szx + sxz
        n22 = -sxx + syy - szz; n23 = syz + szy
        n33 = -sxx - syy + szz
        f2 = (sxx * sxx + sxy * sxy + sxz * sxz + syx * syx + syy * syy + syz * syz
              + szx * szx + szy * szy + szz * szz)
        lam = 0.0
        dp = 0.0
        if f2 > 0.0:
            c2 = -2.0 * f2
            c1 = -8.0 * _det3(sxx, sxy, sxz, syx, syy, syz, szx, szy, szz)
            # det of the symmetric 4x4 by cofactors of the first row
            m0 = _det3(n11, n12, n13, n12, n22, n23, n13, n23, n33)
            m1 = _det3(n01, n12, n13, n02, n22, n23, n03, n23, n33)
            m2 = _det3(n01, n11, n13, n02, n12, n23, n03, n13, n33)
            m3 = _det3(n01, n11, n12, n02, n12, n22, n03, n13, n23)
            c0 = n00 * m0 - n01 * m1 + n02 * m2 - n03 * m3
            lam = np.sqrt(3.0 * f2)  # >= nuclear norm >= top eigenvalue: Newton decreases monotonically
            for it in range(60):
                l2 = lam * lam
                pv = (l2 + c2) * l2 + c1 * lam + c0
                dp = (4.0 * l2 + 2.0 * c2) * lam + c1
                if dp <= 0.0:
                    break
                step = pv / dp
                lam -= step
                if abs(step) <= 1e-16 * lam or step <= 0.0:
                    break
        return f2, lam, dp, n00, n01, n02, n03, n11, n12, n13, n22, n23, n33

    @_nb.njit(cache=True, inline="always")
    def _qcp_one(S, out, A, V):
        """Horn's top eigenpair by Newton on the characteristic quartic and the adjugate (QCP,
        Theobald 2005); falls back to Jacobi sweeps when the top eigenvalue is not well separated."""
        f2, lam, dp, n00, n01, n02, n03, n11, n12, n13, n22, n23, n33 = _horn_quartic(S)
        if f2 == 0.0:
            for p in range(3):
                for q in range(3):
                    out[p, q] = 1.0 if p == q else 0.0
            return
        a00 = n00 - lam; a11 = n11 - lam; a22 = n22 - lam; a33 = n33 - lam
        # columns of the adjugate of (N - lam I); all proportional to the top eigenvector
        best = -1.0
        w = 0.0; x = 0.0; y = 0.0; z = 0.0
        for j in range(4):
            if j == 0:
                q0 = _det3(a11, n12, n13, n12, a22, n23, n13, n23, a33)
                q1 = -_det3(n01, n12, n13, n02, a22, n23, n03, n23, a33)
                q2 = _det3(n01, a11, n13, n02, n12, n23, n03, n13, a33)
                q3 = -_det3(n01, a11, n12, n02, n12, a22, n03, n13, n23)
            elif j == 1:
                q0 = -_det3(n01, n02, n03, n12, a22, n23, n13, n23, a33)
                q1 = _det3(a00, n02, n03, n02, a22, n23, n03, n23, a33)
                q2 = -_det3(a00, n01, n03, n02, n12, n23, n03, n13, a33)
                q3 = _det3(a00, n01, n02, n02, n12, a22, n03, n13, n23)
            elif j == 2:
                q0 = _det3(n01, n02, n03, a11, n12, n13, n13, n23, a33)
                q1 = -_det3(a00, n02, n03, n01, n12, n13, n03, n23, a33)
                q2 = _det3(a00, n01, n03, n01, a11, n13, n03, n13, a33)
                q3 = -_det3(a00, n01, n02, n01, a11, n12, n03, n13, n23)
            else:
                q0 = -_det3(n01, n02, n03, a11, n12, n13, n12, a22, n23)
                q1 = _det3(a00, n02, n03, n01, n12, n13, n02, a22, n23)
                q2 = -_det3(a00, n01, n03, n01, a11, n13, n02, n12, n23)
                q3 = _det3(a00, n01, n02, n01, a11, n12, n02, n12, a22)
            nq = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
            if nq > best:
                best = nq
                w = q0; x = q1; y = q2; z = q3
        # adj = prod(gaps) q q^T: a tiny column means a (nearly) repeated top eigenvalue
        if best <= (QCP_SEPARATION * f2 * np.sqrt(f2)) ** 2:
            _horn_one(S, out, A, V)
            return
        _quat_to_matrix_into(w, x, y, z, out)  # best == w*w + x*x + y*y + z*z: the same norm as Horn's

    @_nb.njit(cache=True)
    def _fit_numba(S, R):
        A = np.empty((4, 4))
        V = np.empty((4, 4))
        for i in range(S.shape[0]):
            _qcp_one(S[i], R[i], A, V)

else:  # pragma: no cover - numba is installed in every supported setup
    _horn_one = None
    _fit_numba = None


def fit_rotations(S) -> np.ndarray:
    """Closest proper rotation to each covariance: ``R_i = argmax_{R in SO(3)} tr(R^T S_i)``.

    Parameters
    ----------
    S : (..., 3, 3) array_like of float
        Covariances ``S_i = sum_j w_ij e_ij ê_ij^T`` (deformed edge × rest edge).

    Returns
    -------
    R : (..., 3, 3) float64
        Proper rotations (``det R = +1``); the identity where ``S_i == 0``.
    """
    S = np.asarray(S, dtype=np.float64)
    shape = S.shape
    if shape[-2:] != (3, 3):
        raise UsageError(f"S: expected an array of shape (..., 3, 3), got {shape}")
    S2 = np.ascontiguousarray(S.reshape(-1, 3, 3))
    if use_numba():
        R = np.empty_like(S2)
        _fit_numba(S2, R)
    else:
        R = _fit_numpy(S2)
    return R.reshape(shape)
