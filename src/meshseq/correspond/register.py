"""Marker-guided non-rigid registration of a source surface onto a target surface.

The correspondence step of deformation transfer (Sumner & Popović 2004): the source mesh is deformed by
one affine transformation per triangle (its fourth vertex along the normal makes it a 3×3 map), solved
for the deformed vertex positions by sparse linear least squares with

- smoothness ``w_s Σ ‖T_i − T_j‖²`` over edge-adjacent triangles,
- identity ``w_i Σ ‖T_j − I‖²`` (keeps the shape where nothing pulls),
- closest points ``w_c Σ ‖x_v − c_v‖²``, ``c_v`` the nearest target vertex whose normal is within 90°
  of the deformed source normal (recomputed every iteration, ``w_c`` raised in stages),
- markers as hard constraints (their source vertices sit on their target vertices).

The three coordinates decouple, so each iteration is one sparse Cholesky factorization and a
three-column solve.  The geometry is scaled to a mean source edge length of 1, so the weights do not
depend on the units.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..core.errors import ConstraintError
from ..geometry import face_normals, local_frames, vertex_normals
from ..linalg import factor_spd

__all__ = ["RegistrationResult", "Registration", "register", "DEFAULT_STAGES"]

#: (closest-point weight, iterations[, identity weight]) per stage, after a first solve with the
#: markers alone.  On horse -> elephant a stiffer identity (0.1 in every stage) leaves fewer folds
#: (1,616 against 1,902) but holds a sphere 5 % of the diagonal off an ellipsoid it should stretch onto.
DEFAULT_STAGES = ((0.1, 4), (1.0, 4), (10.0, 4), (100.0, 4))
#: weight of the smoothness term
SMOOTH_WEIGHT = 1.0
#: weight of the identity term (in a stage that does not give one)
IDENTITY_WEIGHT = 1e-3
#: nearest target vertices tried for a normal-compatible closest point
CLOSEST_K = 32
#: largest mean angle between the frame-to-frame rotations of matched vertices (with ``motion``)
MOTION_DEGREES = 30.0


@dataclass
class RegistrationResult:
    """The deformed source and what the registration measured.

    Attributes
    ----------
    V : (n, 3) float64
        The deformed source vertices, in the target's units.
    residual : dict
        Distances of the deformed source vertices to their closest points (``mean``, ``max``, relative
        to the target's bounding-box diagonal), per stage.
    seconds : float
    """

    V: np.ndarray
    residual: list = field(default_factory=list)
    seconds: float = 0.0


def _triangle_operator(V, F):
    """Sparse ``G`` (3m, n+m): ``G @ X`` stacks the rows of each triangle's ``(T_j)ᵀ`` for positions ``X``.

    ``X`` holds the n vertices then the m fourth vertices; row ``3j + c`` of ``G @ X[:, r]`` is
    ``T_j[r, c]``.
    """
    n, m = len(V), len(F)
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    nr = np.cross(e1, e2)
    ln = np.linalg.norm(nr, axis=1, keepdims=True)
    if np.any(ln[:, 0] <= 1e-12 * np.mean(ln)):
        raise ConstraintError("registration: the source mesh has degenerate (zero-area) triangles")
    e3 = nr / np.sqrt(ln)
    M = np.stack([e1, e2, e3], axis=2)  # columns are the edges
    Minv = np.linalg.inv(M)  # (m, 3, 3): row k, column c
    rows = np.repeat(np.arange(3 * m), 4)
    cols = np.empty((m, 3, 4), np.int64)
    vals = np.empty((m, 3, 4))
    ids = np.stack([F[:, 0], F[:, 1], F[:, 2], n + np.arange(m)], 1)
    for c in range(3):
        cols[:, c, :] = ids
        vals[:, c, 1:] = Minv[:, :, c]
        vals[:, c, 0] = -Minv[:, :, c].sum(1)
    G = sp.csr_matrix((vals.ravel(), (rows, cols.ravel())), shape=(3 * m, n + m))
    fourth = V[F[:, 0]] + e3
    return G, fourth


def _face_adjacency(F):
    """Pairs (i, j) of faces sharing an edge."""
    m = len(F)
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    fid = np.tile(np.arange(m), 3)
    key = E[:, 0] * (F.max() + 1) + E[:, 1]
    order = np.argsort(key, kind="stable")
    k, f = key[order], fid[order]
    same = k[1:] == k[:-1]
    return np.stack([f[:-1][same], f[1:][same]], 1)


def frame_rotations(Vs, F, rings=None) -> np.ndarray:
    """Per vertex, the rotation of its local frame from frame 0 to every frame: ``(T, n, 3, 3)``."""
    F0 = local_frames(Vs[0], F, rings)
    return np.stack([local_frames(V, F, rings) @ F0.transpose(0, 2, 1) for V in Vs])


class Registration:
    """Non-rigid registration of one source mesh onto one target mesh; build once, ``solve`` per marker set.

    Parameters
    ----------
    V_source : (n, 3) float64
    F_source : (m, 3) int64
    V_target : (p, 3) float64
    F_target : (q, 3) int64
    motion : (source frames (T, n, 3), target frames (T, p, 3)), optional
        Two sequences whose frames correspond in time and whose first frames are ``V_source`` and
        ``V_target``.  A closest point then also has to turn the same way as the source vertex from
        frame 0 to the other frames (mean angle between the two rotations below ``motion_degrees``):
        a horse's leg is not pulled onto the elephant's trunk beside it.
    motion_degrees : float
    """

    def __init__(self, V_source, F_source, V_target, F_target, motion=None, motion_degrees: float = MOTION_DEGREES):
        from scipy.spatial import cKDTree

        self.Vs = np.asarray(V_source, float)
        self.Fs = np.asarray(F_source, np.int64)
        self.Vt = np.asarray(V_target, float)
        self.Ft = np.asarray(F_target, np.int64)
        self.n, self.m = len(self.Vs), len(self.Fs)
        el = np.linalg.norm(self.Vs[self.Fs[:, [1, 2, 0]]] - self.Vs[self.Fs], axis=2)
        self.unit = float(el.mean())
        self.diagonal_t = float(np.linalg.norm(np.ptp(self.Vt, axis=0)))
        G, fourth = _triangle_operator(self.Vs / self.unit, self.Fs)
        self.G = G.tocsr()
        adj = _face_adjacency(self.Fs)
        r = np.arange(3 * len(adj))
        Sel = sp.csr_matrix((np.r_[np.ones(3 * len(adj)), -np.ones(3 * len(adj))],
                             (np.r_[r, r], np.r_[(3 * adj[:, [0]] + np.arange(3)).ravel(),
                                                 (3 * adj[:, [1]] + np.arange(3)).ravel()])),
                            shape=(3 * len(adj), 3 * self.m))
        self.S = (Sel @ self.G).tocsr()
        self.StS = (self.S.T @ self.S).tocsr()
        self.GtG = (self.G.T @ self.G).tocsr()
        self.ident = np.zeros((3 * self.m, 3))
        for c in range(3):
            self.ident[c::3, c] = 1.0
        self.Gt_ident = self.G.T @ self.ident
        self.tree = cKDTree(self.Vt / self.unit)
        self.Nt = vertex_normals(self.Vt, self.Ft)
        self.motion = None
        if motion is not None:
            Ms, Mt = (np.asarray(x, float) for x in motion)
            if len(Ms) != len(Mt) or len(Ms) < 2:
                raise ConstraintError(f"registration motion: expected two sequences of one length (>= 2 frames), "
                                      f"got {len(Ms)} and {len(Mt)} frames")
            self.motion = (frame_rotations(Ms, self.Fs)[1:], frame_rotations(Mt, self.Ft)[1:])
            self.motion_cos = float(np.cos(np.radians(motion_degrees)))

    def _closest(self, X):
        """Normal-compatible (and motion-compatible) nearest target vertex per deformed source vertex;
        weight 0 where none."""
        Ns = vertex_normals(X, self.Fs)
        d, idx = self.tree.query(X, k=CLOSEST_K)
        ok = np.einsum("ikj,ij->ik", self.Nt[idx], Ns) > 0
        if self.motion is not None:
            Rs, Rt = self.motion  # (T-1, n, 3, 3), (T-1, p, 3, 3)
            # cos of the angle between R_s and R_t: (tr(R_sᵀ R_t) − 1) / 2, averaged over the frames
            tr = np.einsum("tiab,tikab->ik", Rs, Rt[:, idx]) / len(Rs)
            ok &= (tr - 1) / 2 > self.motion_cos
        first = np.argmax(ok, axis=1)
        valid = ok[np.arange(self.n), first]
        c = self.tree.data[idx[np.arange(self.n), first]]
        return c, valid, d[np.arange(self.n), first]

    def _flipped(self, X):
        """Triangles of the deformed source ``X`` (in registration units) facing against the normals of
        their vertices' nearest target vertices."""
        _, idx = self.tree.query(X, k=1)
        ns = face_normals(X, self.Fs, unit=False)
        return np.einsum("ij,ij->i", ns, self.Nt[idx][self.Fs].sum(1)) <= 0

    def solve(self, source_ids, target_points, stages=DEFAULT_STAGES, backend: str = "auto") -> RegistrationResult:
        """Deform the source onto the target.

        Parameters
        ----------
        source_ids : (k,) int
            Marker vertices of the source.
        target_points : (k, 3) float64
            Where they go (the target marker vertices).
        stages : sequence of (weight, iterations[, identity weight])

        Returns
        -------
        RegistrationResult
        """
        t0 = time.perf_counter()
        ids = np.asarray(source_ids, np.int64)
        P = np.asarray(target_points, float) / self.unit
        if len(np.unique(ids)) != len(ids):
            raise ConstraintError("registration: a source marker vertex appears twice")
        N = self.n + self.m
        free = np.ones(N, bool)
        free[ids] = False
        fi = np.where(free)[0]
        X = np.empty((N, 3))
        X[ids] = P
        cur = {}

        def weights(w_i):
            if cur.get("w_i") != w_i:
                cur.update(w_i=w_i, base=(SMOOTH_WEIGHT * self.StS + w_i * self.GtG).tocsr(), rhs0=w_i * self.Gt_ident)
            return cur["base"], cur["rhs0"]
        residual = []

        def solve(wc, target, w_i):
            base, rhs0 = weights(w_i)
            A = (base + sp.diags(wc)).tocsc()
            rhs = rhs0 + wc[:, None] * target - A[:, ids] @ P
            X[fi] = factor_spd(A[fi][:, fi], backend=backend).solve(rhs[fi])

        def record(weight):
            _, valid, dist = self._closest(X[: self.n])
            residual.append({"weight": float(weight), "mean": float(dist.mean() * self.unit / self.diagonal_t),
                             "max": float(dist.max() * self.unit / self.diagonal_t),
                             "unmatched": int((~valid).sum()), "flipped": int(self._flipped(X[: self.n]).sum())})

        wc = np.zeros(N)
        target = np.zeros((N, 3))
        stages = [tuple(st) + (IDENTITY_WEIGHT,) * (3 - len(st)) for st in stages]
        solve(wc, target, stages[0][2])  # the markers alone
        record(0.0)
        for weight, iters, w_i in stages:
            for _ in range(int(iters)):
                c, valid, _ = self._closest(X[: self.n])
                wc[: self.n] = weight * valid
                target[: self.n] = c
                solve(wc, target, w_i)
            record(weight)
        return RegistrationResult(X[: self.n] * self.unit, residual, time.perf_counter() - t0)


def register(V_source, F_source, V_target, F_target, source_ids, target_ids, stages=DEFAULT_STAGES, motion=None):
    """One-call registration: markers are vertex ids on both meshes.  Returns a :class:`RegistrationResult`."""
    reg = Registration(V_source, F_source, V_target, F_target, motion=motion)
    return reg.solve(source_ids, np.asarray(V_target, float)[np.asarray(target_ids, np.int64)], stages)
