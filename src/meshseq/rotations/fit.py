"""Best rotation per vertex from a 3×3 covariance: ``R_i = argmax tr(R^T S_i)`` over proper rotations.

Two paths giving the same numbers (to round-off) for non-degenerate ``S``:

- numba: Horn's quaternion method, the top eigenvector of the 4×4 symmetric Horn matrix found by
  cyclic Jacobi sweeps (a unit quaternion is always a proper rotation, never a reflection);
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

import os

import numpy as np

__all__ = ["fit_rotations", "use_numba", "HAVE_NUMBA"]

try:
    import numba as _nb

    HAVE_NUMBA = True
except ImportError:  # numba is an optional extra
    _nb = None
    HAVE_NUMBA = False

#: covariances with Frobenius norm below this times the largest one count as zero (identity)
ZERO_COVARIANCE_RTOL = 1e-300


def use_numba() -> bool:
    """Whether the numba kernels run (numba importable and ``MESHSEQ_NO_NUMBA`` unset or 0)."""
    return HAVE_NUMBA and os.environ.get("MESHSEQ_NO_NUMBA", "0") in ("", "0")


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
    def _horn_one(S, out):
        # Horn matrix for maximizing tr(R^T S), S = sum deformed x rest^T; M = S^T in Horn's notation
        sxx = S[0, 0]; sxy = S[1, 0]; sxz = S[2, 0]
        syx = S[0, 1]; syy = S[1, 1]; syz = S[2, 1]
        szx = S[0, 2]; szy = S[1, 2]; szz = S[2, 2]
        A = np.empty((4, 4))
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
        V = np.eye(4)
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
        w = V[0, best]; x = V[1, best]; y = V[2, best]; z = V[3, best]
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

    @_nb.njit(cache=True, parallel=False)
    def _fit_numba(S, R):
        for i in range(S.shape[0]):
            _horn_one(S[i], R[i])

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
        from ..errors import UsageError

        raise UsageError(f"S: expected an array of shape (..., 3, 3), got {shape}")
    S2 = np.ascontiguousarray(S.reshape(-1, 3, 3))
    if use_numba():
        R = np.empty_like(S2)
        _fit_numba(S2, R)
    else:
        R = _fit_numpy(S2)
    return R.reshape(shape)
