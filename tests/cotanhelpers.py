"""Helpers shared by the cotan solver tests: an independent per-frame reference solve and test motions."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from meshseq.geometry import cotan_weights
from meshseq.spacetime._kernels import rhs_batch


def reference_solve(F, con, Vs, D, Uc):
    """Each frame: cotan weights, L = D - W, blocks sliced, spsolve (no shared state)."""
    n = Vs.shape[1]
    free = np.setdiff1d(np.arange(n), con)
    out = np.empty_like(Vs)
    for t in range(Vs.shape[0]):
        W = cotan_weights(Vs[t], F)
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        b = rhs_batch(W, Vs[t : t + 1], D[t : t + 1])[:, 0]
        out[t, con] = Uc[t]
        out[t, free] = spla.spsolve(L[free][:, free].tocsc(), b[free] - L[free][:, con] @ Uc[t])
    return out


def random_rotations(rng, B, n, scale=0.3):
    from meshseq.rotations.quaternion import log_to_matrix

    return log_to_matrix(rng.normal(scale=scale, size=(B, n, 3)))


def rigid(V, angle=0.7, shift=(0.3, -0.2, 1.1)):
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return V @ R.T + np.asarray(shift)
