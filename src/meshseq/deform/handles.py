"""Handle layer: named vertex sets moved rigidly, or by one anchor with the rotation solved (paper §2).

A *handle* is a named set of vertices.  At a solve every handle gets one target:

- :class:`Rigid` — a full rigid transform ``v -> R (v - c) + c + t`` (``c`` the handle centroid unless
  given); all its vertices are hard constraints;
- :class:`Anchor` — only one point (the handle centroid, or one of its vertices) is placed; the
  handle's vertices move rigidly together, ``u_k = R_h (v_k - a) + p``, and the rotation ``R_h`` is
  found by the optimization.

Handles without a target stay where they are in the rest mesh.  Vertices in no handle are free.

ALS with anchors is block-coordinate descent on the eq. (2) energy with ``R_k = R_h`` for the vertices of
an anchored handle: (1) global step for the free vertices, (2) per anchored handle the exact
Procrustes update of ``R_h`` (the energy terms across the handle boundary are quadratic in ``u_k`` and
linear in ``R_h``), (3) local step for every other vertex.  Every step minimizes exactly over its block,
so the energy never increases.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..core.errors import UsageError
from ..rotations.fit import fit_rotations
from .deformer import DEFAULT_TOL, Deformer, DeformResult
from .system import check_ids, tie_break

__all__ = ["Rigid", "Anchor", "HandleDeformer", "deform_handles"]

#: a handle rotation must satisfy ||R^T R - I|| and |det R - 1| below this
ROTATION_TOL = 1e-6


@dataclass(frozen=True)
class Rigid:
    """Move a handle by ``v -> R (v - center) + center + translation``.

    Parameters
    ----------
    rotation : (3, 3) float64, optional
        Proper rotation (identity when absent).
    translation : (3,) float64, optional
    center : (3,) float64, optional
        Centre of the rotation (the handle centroid in the rest mesh when absent).
    """

    rotation: object = None
    translation: object = None
    center: object = None


@dataclass(frozen=True)
class Anchor:
    """Place one point of a handle at ``position``; the handle's rotation is solved.

    Parameters
    ----------
    position : (3,) float64
        Where the anchor goes.
    vertex : int, optional
        The anchor vertex (a member of the handle); the handle centroid when absent.
    """

    position: object
    vertex: int | None = None


def _vec3(x, name) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise UsageError(f"{name}: expected 3 finite numbers, got {np.asarray(x).tolist()!r}")
    return a


def _rotation(x, name) -> np.ndarray:
    R = np.asarray(x, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise UsageError(f"{name}: expected a (3, 3) rotation matrix, got shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOL or abs(np.linalg.det(R) - 1) > ROTATION_TOL:
        raise UsageError(f"{name}: expected a proper rotation (R^T R = I, det R = 1), got det {np.linalg.det(R):.6g}")
    return R


class HandleDeformer:
    """Deformer over named handles; factors once in the constructor.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    handles : dict of str -> (k,) int
        Disjoint vertex sets.
    weights : {"uniform", "cotan"}
    **kwargs
        Passed to :class:`Deformer` (``control_mesh``, ``backend``).

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> hd = HandleDeformer(V, F, {"base": [0, 1, 2]})
    >>> r = hd.solve({"base": Rigid(translation=[0, 0, 2.0])}, init="linear")
    >>> bool(np.allclose(r.vertices, V + [0, 0, 2.0]))
    True
    """

    def __init__(self, V, F, handles: dict, weights: str = "uniform", **kwargs):
        if not isinstance(handles, dict) or not handles:
            raise UsageError("handles: expected a non-empty dict of name -> vertex ids")
        n = np.asarray(V).shape[0] if np.asarray(V).ndim == 2 else -1
        self.names = [str(k) for k in handles]
        ids = [check_ids(handles[k], max(n, 0), f"handles.{k}") for k in handles]
        for k, a in zip(self.names, ids):
            if a.size == 0:
                raise UsageError(f"handles.{k}: expected at least one vertex, got none")
        allids = np.concatenate(ids)
        u, c = np.unique(allids, return_counts=True)
        if np.any(c > 1):
            v = int(u[c > 1][0])
            owners = [k for k, a in zip(self.names, ids) if v in a]
            raise UsageError(f"handles: expected disjoint handles, got vertex {v} in {owners[0]!r} and {owners[1]!r}")
        self.deformer = Deformer(V, F, allids, weights, **kwargs)
        self.V = self.deformer.V
        self.handles = dict(zip(self.names, ids))
        off = np.cumsum([0] + [a.size for a in ids])
        self._rows = {k: np.arange(off[i], off[i + 1]) for i, k in enumerate(self.names)}
        sys_ = self.deformer.system
        self._boundary = {}
        inh = np.zeros(sys_.n, np.int64) - 1
        for i, a in enumerate(ids):
            inh[a] = i
        rows = np.repeat(np.arange(sys_.n), np.diff(sys_.indptr))
        for i, k in enumerate(self.names):
            e = np.flatnonzero((inh[rows] == i) & (inh[sys_.indices] != i))
            # directed edges k -> j leaving the handle; the reverse edge j -> k has the same weight
            self._boundary[k] = (rows[e], sys_.indices[e], sys_.w[e])

    def _resolve(self, targets: dict):
        if not isinstance(targets, dict):
            raise UsageError(f"targets: expected a dict of handle name -> Rigid or Anchor, got {type(targets).__name__}")
        unknown = [k for k in targets if k not in self.handles]
        if unknown:
            raise UsageError(f"targets: unknown handle {unknown[0]!r} (have {self.names})")
        C = np.empty((sum(a.size for a in self.handles.values()), 3))
        anchors = {}
        for k in self.names:
            ids = self.handles[k]
            P = self.V[ids]
            t = targets.get(k, Rigid())
            if isinstance(t, Rigid):
                R = np.eye(3) if t.rotation is None else _rotation(t.rotation, f"targets.{k}.rotation")
                tr = np.zeros(3) if t.translation is None else _vec3(t.translation, f"targets.{k}.translation")
                c = P.mean(0) if t.center is None else _vec3(t.center, f"targets.{k}.center")
                # without a rotation, translate exactly (no round-off through the centre)
                C[self._rows[k]] = P + tr if t.rotation is None else (P - c) @ R.T + c + tr
            elif isinstance(t, Anchor):
                pos = _vec3(t.position, f"targets.{k}.position")
                if t.vertex is None:
                    a = P.mean(0)
                else:
                    if int(t.vertex) not in set(ids.tolist()):
                        raise UsageError(f"targets.{k}.vertex: expected a vertex of handle {k!r}, got {t.vertex}")
                    a = self.V[int(t.vertex)]
                anchors[k] = (a, pos)
                C[self._rows[k]] = P - a + pos
            else:
                raise UsageError(f"targets.{k}: expected Rigid or Anchor, got {type(t).__name__}")
        return C, anchors

    def _procrustes(self, k, a, p, U, R) -> np.ndarray:
        src, dst, w = self._boundary[k]
        if src.size == 0:
            return np.eye(3)
        V = self.V
        Pk = V[src] - a
        S = np.einsum("e,ea,eb->ab", w, U[dst] - p, V[dst] - a)
        q = U[dst] - p + np.einsum("eab,eb->ea", R[dst], V[src] - V[dst])
        S += np.einsum("e,ea,eb->ab", w, q, Pk)
        return fit_rotations(tie_break(S[None]))[0]

    def solve(self, targets: dict, iterations: int = 10, init="rest", tol: float = DEFAULT_TOL) -> DeformResult:
        """Deform with one target per handle.

        Parameters
        ----------
        targets : dict of str -> Rigid | Anchor
            Handles left out stay at rest.
        iterations : int
        init : {"rest", "subspace", "linear", "two_pass"} or (n, 3) array
            As :meth:`Deformer.solve`; anchored handles start unrotated.
        tol : float

        Returns
        -------
        DeformResult
            With ``handle_rotations``: name -> (3, 3) rotation of every anchored handle.
        """
        d = self.deformer
        C, anchors = self._resolve(targets)
        if not anchors:
            return d.solve(C, iterations=iterations, init=init, tol=tol)
        sys_ = d.system
        t0 = time.perf_counter()
        U, _ = d.initial_guess(C, init)
        Rh = {k: np.eye(3) for k in anchors}

        def rotations(U):
            R = sys_.fit(U)
            for k in anchors:
                R[self.handles[k]] = Rh[k]
            return R

        def place(U, Call):
            for k, (a, p) in anchors.items():
                rows = self._rows[k]
                Call[rows] = (self.V[self.handles[k]] - a) @ Rh[k].T + p
                U[self.handles[k]] = Call[rows]

        Call = d._all_constrained(C, U)
        R = rotations(U)
        t_init = time.perf_counter() - t0
        energies = []
        prev = sys_.energy(U, R)
        converged = False
        k_it = 0
        t1 = time.perf_counter()
        for k_it in range(1, iterations + 1):
            U = sys_.solve(sys_.rhs(R), Call)
            for k, (a, p) in anchors.items():
                Rh[k] = self._procrustes(k, a, p, U, R)
                R[self.handles[k]] = Rh[k]
                place(U, Call)
            R = rotations(U)
            e = sys_.energy(U, R)
            energies.append(e)
            if prev <= 0.0 or (prev - e) <= tol * prev:
                converged = True
                break
            prev = e
        t_solve = time.perf_counter() - t1
        return DeformResult(U, energies, R, k_it, {"init": t_init, "solve": t_solve, "per_iteration": t_solve / max(k_it, 1)},
                            converged, "als", {k: Rh[k].copy() for k in anchors})


def deform_handles(V, F, handles: dict, targets: dict, weights: str = "uniform", iterations: int = 10, init="rest",
                   tol: float = DEFAULT_TOL, **kwargs) -> DeformResult:
    """One-call form: ``HandleDeformer(V, F, handles, weights, **kwargs).solve(targets, ...)``."""
    return HandleDeformer(V, F, handles, weights, **kwargs).solve(targets, iterations=iterations, init=init, tol=tol)
