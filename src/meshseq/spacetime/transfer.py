"""Control mesh transfer (paper §3.2): a control mesh given at frame 0 follows the sequence.

Each control vertex ``ṽ_j`` is bound to the ``n_b`` fine vertices with the
largest mean value coordinates of it (column ``j`` of ``W`` in ``V^f = W V^c``)
and stored in their local frames at frame 0: ``x_m = Fr_{i_m}^T (ṽ_j - v_{i_m})``.
At another frame it is the uniform blend of ``v_{i_m} + Fr_{i_m} x_m`` over the
``n_b`` vertices, like linear blend skinning with the fine vertices as bones.
"""

from __future__ import annotations

import numpy as np

from ..geometry import local_frames, mean_value_coordinates, one_rings

__all__ = ["ControlMeshTransfer"]


class ControlMeshTransfer:
    """Bind a control mesh to frame 0 of a sequence once; place it at any frame.

    Parameters
    ----------
    V0 : (n, 3) float64
        Fine mesh at frame 0.
    F : (m, 3) int64
    Vc : (nc, 3) float64
        Control mesh vertices at frame 0.
    Fc : (mc, 3) int64
        Control mesh triangles (closed).
    n_b : int
        Fine vertices each control vertex is bound to.
    W : (n, nc) array, optional
        Mean value coordinates of the fine vertices in the control mesh (computed when absent).

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> W = np.eye(4)                       # bind each control vertex to one fine vertex
    >>> t = ControlMeshTransfer(V, F, 2 * V, F, n_b=1, W=W)
    >>> np.allclose(t.place(V + 5.0), 2 * V + 5.0)  # a translated frame moves the control mesh along
    True
    """

    def __init__(self, V0, F, Vc, Fc, n_b: int = 8, W=None):
        V0 = np.asarray(V0, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.Vc = np.asarray(Vc, dtype=np.float64)
        self.Fc = np.asarray(Fc, dtype=np.int64)
        self.rings = one_rings(self.F, V0.shape[0])
        if W is None:
            W = mean_value_coordinates(V0, self.Vc, self.Fc)
        W = W.toarray() if hasattr(W, "toarray") else np.asarray(W, dtype=np.float64)
        nb = int(min(max(n_b, 1), V0.shape[0]))
        # the n_b fine vertices with the largest weight of each control vertex (column of W)
        self.bind = np.argsort(-W, axis=0)[:nb].T.copy()  # (nc, nb)
        Fr = local_frames(V0, self.F, self.rings)
        d = self.Vc[:, None, :] - V0[self.bind]  # (nc, nb, 3)
        self.local = np.einsum("cmab,cma->cmb", Fr[self.bind], d)

    def place(self, V, frames=None) -> np.ndarray:
        """Control mesh vertices ``(nc, 3)`` for a frame of the fine mesh ``V (n, 3)``."""
        V = np.asarray(V, dtype=np.float64)
        Fr = local_frames(V, self.F, self.rings) if frames is None else frames
        P = V[self.bind] + np.einsum("cmab,cmb->cma", Fr[self.bind], self.local)
        return P.mean(axis=1)
