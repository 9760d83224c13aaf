"""Two-pass linear editing (after Lipman, Sorkine, Levin & Cohen-Or 2005): linear frames, then positions.

Pass 1: per-vertex frames ``G_i`` (3×3) minimize ``sum_ij w_ij ||G_j - G_i A_ij||_F^2`` where
``A_ij = Fr_i^T Fr_j`` is the rest transition between the local frames of neighbours (rotation
invariant), with the frames of constrained vertices fixed to ``R_h Fr_i``.  The three rows of ``G``
decouple and share one sparse (3n_f × 3n_f) system, factored once per deformer.  The frames are then
orthonormalized (polar) and ``R_i = G_i Fr_i^T``.  Pass 2 is the ordinary global step with these R.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..geometry.frames import local_frames
from ..linalg import CholeskyFactor
from ..rotations.fit import fit_rotations

__all__ = ["two_pass_frames", "patch_rotations"]


def patch_rotations(deformer, targets: np.ndarray) -> np.ndarray:
    """Best rigid rotation rest -> target of each connected patch of constrained vertices; (k, 3, 3).

    A patch with fewer than three non-collinear vertices gets the identity.
    """
    sys_ = deformer.system
    c = deformer.constrained
    R = np.broadcast_to(np.eye(3), (c.size, 3, 3)).copy()
    if c.size == 0:
        return R
    sub = sys_.W[c][:, c]
    ncomp, lab = connected_components(sub, directed=False)
    for k in range(ncomp):
        m = lab == k
        if m.sum() < 3:
            continue
        P = deformer.V[c[m]]
        Q = targets[m]
        P0 = P - P.mean(0)
        Q0 = Q - Q.mean(0)
        S = Q0.T @ P0
        sv = np.linalg.svd(P0, compute_uv=False)
        if sv[1] <= 1e-9 * max(sv[0], 1e-300):
            continue
        R[m] = fit_rotations(S[None])[0]
    return R


class _FrameSystem:
    def __init__(self, deformer):
        sys_ = deformer.system
        n = sys_.n
        self.Fr = local_frames(deformer.V, deformer.F, (sys_.indptr, sys_.indices))
        rows = np.repeat(np.arange(n), np.diff(sys_.indptr))
        cols = sys_.indices
        A = np.einsum("kba,kbc->kac", self.Fr[rows], self.Fr[cols])  # Fr_i^T Fr_j
        w = sys_.w
        deg = np.asarray(sys_.W.sum(axis=1)).ravel()
        # block (i, j) = -w_ij A_ij, diagonal blocks deg_i I  (3n × 3n, vertex-major)
        bi = (3 * rows)[:, None, None] + np.arange(3)[None, :, None] + np.zeros((1, 1, 3), np.int64)
        bj = (3 * cols)[:, None, None] + np.zeros((1, 3, 1), np.int64) + np.arange(3)[None, None, :]
        data = (-w[:, None, None] * A)
        di = np.arange(3 * n)
        M = sp.csr_matrix(
            (np.concatenate([data.ravel(), np.repeat(deg, 3)]), (np.concatenate([bi.ravel(), di]), np.concatenate([bj.ravel(), di]))),
            shape=(3 * n, 3 * n),
        )
        c = sys_.constrained
        free3 = (3 * sys_.free[:, None] + np.arange(3)).ravel()
        con3 = (3 * c[:, None] + np.arange(3)).ravel()
        self.free3, self.con3 = free3, con3
        self.M_fc = M[free3][:, con3].tocsr()
        self.factor = CholeskyFactor(M[free3][:, free3].tocsc()) if free3.size else None


def two_pass_frames(deformer, targets: np.ndarray, handle_rotations=None) -> np.ndarray:
    """Pass 1 of two-pass editing: per-vertex rotations (n, 3, 3) from linearly solved frames."""
    fs = getattr(deformer, "_frame_system", None)
    if fs is None:
        fs = deformer._frame_system = _FrameSystem(deformer)
    sys_ = deformer.system
    n = sys_.n
    Rh = patch_rotations(deformer, targets) if handle_rotations is None else np.asarray(handle_rotations, dtype=np.float64)
    Rc = np.concatenate([Rh, np.broadcast_to(np.eye(3), (sys_.auto_anchored.size, 3, 3))])
    Gc = Rc @ fs.Fr[sys_.constrained]  # (k, 3, 3); y-vectors are the rows of G
    # unknown layout: x[3 i + a, r] = G_i[r, a]
    Xc = Gc.transpose(0, 2, 1).reshape(-1, 3)
    G = np.empty((n, 3, 3))
    G[sys_.constrained] = Gc
    if fs.factor is not None:
        Xf = fs.factor.solve(-(fs.M_fc @ Xc)) if Xc.size else np.zeros((fs.free3.size, 3))
        G[sys_.free] = Xf.reshape(-1, 3, 3).transpose(0, 2, 1)
    G = fit_rotations(G)
    return G @ fs.Fr.transpose(0, 2, 1)
