"""Keyframe deformer: alternating least squares (paper §2, eq. 2–3) and its baselines.

Examples
--------
>>> import numpy as np
>>> from meshseq.deform import Deformer
>>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
>>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
>>> d = Deformer(V, F, constrained=[0, 1], weights="uniform")
>>> r = d.solve(V[[0, 1]] + [5.0, 0, 0], iterations=5, init="linear")
>>> bool(np.allclose(r.vertices, V + [5.0, 0, 0]))
True
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..core.errors import UsageError
from ..core.sequence import validate_mesh
from .baselines import two_pass_frames
from .subspace import SubspaceSolver
from .system import ArapSystem

__all__ = ["Deformer", "DeformResult", "deform", "Method"]

Method = Literal["als", "subspace", "linear", "two_pass"]
Init = Literal["rest", "subspace", "linear", "two_pass"]

#: default relative energy decrease below which ALS stops
DEFAULT_TOL = 1e-6


@dataclass
class DeformResult:
    """Result of one deformation.

    Attributes
    ----------
    vertices : (n, 3) float64
        Deformed positions; constrained rows equal the targets exactly.
    energies : list of float
        ``energies[k]`` is the eq. (2) energy (plus soft terms, if any) after iteration ``k``, with
        the rotations fitted to those positions; non-increasing.  For the non-iterative methods
        ("linear", "two_pass", "subspace" alone) one entry: the energy of the result.
    rotations : (n, 3, 3) float64
        World-space rotation rest -> deformed of every vertex, fitted to ``vertices``.
    iterations : int
        ALS iterations run.
    timings : dict
        Seconds: ``init``, ``solve`` (all iterations), ``per_iteration``.
    converged : bool
        Stopped on the relative decrease tolerance.
    method : str
    handle_rotations : dict of str -> (3, 3) float64
        Solved rotation of every anchored handle (handle layer only).
    """

    vertices: np.ndarray
    energies: list
    rotations: np.ndarray
    iterations: int = 0
    timings: dict = field(default_factory=dict)
    converged: bool = False
    method: str = "als"
    handle_rotations: dict = field(default_factory=dict)


class Deformer:
    """As-rigid-as-possible deformer with hard positional constraints; factors in the constructor.

    Parameters
    ----------
    V : (n, 3) array_like of float
        Rest positions.
    F : (m, 3) array_like of int
    constrained : (k,) array_like of int
        Vertex ids whose positions are given at every :meth:`solve`.
    weights : {"uniform", "cotan"}
        Edge weights of eq. (2): ``uniform`` as in the paper, or clamped cotangent weights.
    soft : (s,) array_like of int, optional
        Softly constrained vertex ids (pulled to ``soft_targets`` with ``soft_weights``).
    soft_weights : float or (s,) float
    control_mesh : (Vc, Fc) tuple or path, optional
        Closed control mesh for ``init="subspace"`` (arrays; read a file with
        :func:`meshseq.io.read_control_mesh`); generated
        automatically when absent (see :func:`meshseq.geometry.control_mesh`).
    backend : str
        Sparse Cholesky backend (``"auto"``: CHOLMOD > cholespy > scipy).

    Raises
    ------
    FormatError
        Bad arrays.
    UsageError
        Bad ids or options.
    ConstraintError
        A connected component with no constrained vertex (undetermined).
    """

    def __init__(self, V, F, constrained, weights: str = "uniform", *, soft=None, soft_weights=1.0,
                 control_mesh=None, backend: str = "auto"):
        Vs, F = validate_mesh(V, F, source="Deformer", warn=False)
        if Vs.shape[0] != 1:
            raise UsageError(f"V: expected one mesh (n, 3), got {Vs.shape[0]} frames")
        self.V = Vs[0]
        self.F = F
        self.n = self.V.shape[0]
        if weights not in ("uniform", "cotan"):
            raise UsageError(f"weights: expected 'uniform' or 'cotan', got {weights!r}")
        self.weights = weights
        t0 = time.perf_counter()
        self.system = ArapSystem(self.V, F, constrained, weights, soft=soft, soft_weights=soft_weights, backend=backend)
        self.constrained = self.system.user_constrained
        self._control_mesh_arg = control_mesh
        self._subspace = None
        self.build_time = time.perf_counter() - t0

    # ---------------------------------------------------------------- helpers
    def _targets(self, targets) -> np.ndarray:
        T = np.asarray(targets, dtype=np.float64)
        k = self.constrained.size
        if T.shape != (k, 3):
            raise UsageError(f"targets: expected shape ({k}, 3) for {k} constrained vertices, got {T.shape}")
        if not np.all(np.isfinite(T)):
            raise UsageError("targets: expected finite positions, got NaN or inf")
        return T

    def _all_constrained(self, targets: np.ndarray, U_anchor: np.ndarray | None = None) -> np.ndarray:
        """Positions of system.constrained: the targets, then auto-anchored vertices (where ``U_anchor`` has them)."""
        anch = self.system.auto_anchored
        src = self.V if U_anchor is None else U_anchor
        return np.concatenate([targets, src[anch]]) if anch.size else targets

    def _soft_targets(self, soft_targets):
        s = self.system.soft
        if not s.size:
            return None
        if soft_targets is None:
            return self.V[s]
        St = np.asarray(soft_targets, dtype=np.float64)
        if St.shape != (s.size, 3):
            raise UsageError(f"soft_targets: expected shape ({s.size}, 3), got {St.shape}")
        return St

    def energy(self, U, R=None) -> float:
        """Eq. (2) energy of positions U (n, 3) with this deformer's weights.

        Parameters
        ----------
        U : (n, 3) float64
        R : (n, 3, 3) float64, optional
            Rotations; the optimal ones for ``U`` when absent (then this is ``min_R E(U, R)``).
        """
        U = np.asarray(U, dtype=np.float64)
        if U.shape != (self.n, 3):
            raise UsageError(f"U: expected shape ({self.n}, 3), got {U.shape}")
        return self.system.energy(U, R)

    def _total(self, U, R, St) -> float:
        e = self.system.energy(U, R)
        return e + self.system.soft_energy(U, St) if St is not None else e

    # ---------------------------------------------------------------- baselines
    def linear(self, targets, soft_targets=None) -> np.ndarray:
        """Linear Laplacian editing (Sorkine et al. 2004, membrane form): the global step with all
        ``R_i = I``, i.e. keep the rest differential coordinates ``L V`` unrotated. Returns (n, 3)."""
        T = self._targets(targets)
        R = np.broadcast_to(np.eye(3), (self.n, 3, 3))
        return self.system.solve(self.system.rhs(np.ascontiguousarray(R)), self._all_constrained(T), self._soft_targets(soft_targets))

    def two_pass(self, targets, soft_targets=None, handle_rotations=None) -> tuple[np.ndarray, np.ndarray]:
        """Two-pass linear editing (after Lipman et al. 2005); returns ``(U (n,3), R (n,3,3))``.

        Pass 1 solves per-vertex frames linearly from the rest frame-to-frame transitions, with the
        constrained vertices' frames fixed to a handle rotation (``handle_rotations`` (k,3,3), or
        per constrained patch the best rigid fit of rest -> target positions); the frames are then
        orthonormalized.  Pass 2 reconstructs positions with the rest edges rotated by them.
        """
        T = self._targets(targets)
        R = two_pass_frames(self, T, handle_rotations)
        U = self.system.solve(self.system.rhs(R), self._all_constrained(T), self._soft_targets(soft_targets))
        return U, R

    # ---------------------------------------------------------------- subspace
    def subspace(self, targets, iterations: int = 8):
        """Subspace solution (paper §2, Huang et al. 2006): see :class:`meshseq.deform.subspace.SubspaceSolver`.
        Returns ``(U (n,3), R (n,3,3))`` with the constrained rows snapped to the targets."""
        T = self._targets(targets)
        if self._subspace is None:
            self._subspace = SubspaceSolver(self, self._control_mesh_arg)
        return self._subspace.solve(T, iterations=iterations)

    # ---------------------------------------------------------------- ALS
    def initial_guess(self, targets, init="rest"):
        """``(U0, R0_or_None)`` for an ``init`` option of :meth:`solve`."""
        T = self._targets(targets)
        if isinstance(init, str):
            if init == "rest":
                U0 = self.V.copy()
                R0 = None
            elif init == "linear":
                U0, R0 = self.linear(T), None
            elif init == "two_pass":
                U0, R0 = self.two_pass(T)
                R0 = None  # re-fit: the energy monotonicity is with respect to fitted rotations
            elif init == "subspace":
                U0, R0 = self.subspace(T)
                R0 = None
            else:
                raise UsageError(f"init: expected 'rest', 'subspace', 'linear', 'two_pass' or an (n, 3) array, got {init!r}")
        else:
            U0 = np.array(init, dtype=np.float64)
            if U0.shape != (self.n, 3):
                raise UsageError(f"init: expected an array of shape ({self.n}, 3), got {U0.shape}")
            if not np.all(np.isfinite(U0)):
                raise UsageError("init: expected finite positions, got NaN or inf")
            R0 = None
        U0[self.constrained] = T
        return U0, R0

    def solve(self, targets, iterations: int = 10, init="rest", tol: float = DEFAULT_TOL, method: Method = "als",
              soft_targets=None, callback=None) -> DeformResult:
        """Deform so that the constrained vertices land on ``targets``.

        Parameters
        ----------
        targets : (k, 3) float64
            Positions of ``constrained`` in order.
        iterations : int
            Maximum ALS iterations (``method="als"``).
        init : {"rest", "subspace", "linear", "two_pass"} or (n, 3) array
            Initial guess; ``"rest"`` is the rest mesh with the constrained rows set to the targets.
            Any array warm-starts (its constrained rows are replaced by the targets).
        tol : float
            Stop when ``(E_{k-1} - E_k) / E_{k-1} < tol``.
        method : {"als", "subspace", "linear", "two_pass"}
            ``als`` iterates from ``init``; the others return their one-shot solution (for comparison).
        soft_targets : (s, 3) float64, optional
            Targets of the soft constraints (their rest positions when absent).
        callback : callable, optional
            ``callback(k, U, energy)`` after every iteration.

        Returns
        -------
        DeformResult
        """
        T = self._targets(targets)
        if not isinstance(iterations, (int, np.integer)) or iterations < 0:
            raise UsageError(f"iterations: expected a non-negative integer, got {iterations!r}")
        St = self._soft_targets(soft_targets)
        sys_ = self.system
        t0 = time.perf_counter()
        if method in ("linear", "two_pass", "subspace"):
            if method == "linear":
                U = self.linear(T, St)
            elif method == "two_pass":
                U = self.two_pass(T, St)[0]
            else:
                U = self.subspace(T)[0]
            R = sys_.fit(U)
            t = time.perf_counter() - t0
            return DeformResult(U, [self._total(U, R, St)], R, 0, {"init": t, "solve": 0.0, "per_iteration": 0.0}, True, method)
        if method != "als":
            raise UsageError(f"method: expected 'als', 'subspace', 'linear' or 'two_pass', got {method!r}")
        U, R = self.initial_guess(T, init)
        C = self._all_constrained(T, U)
        if R is None:
            R = sys_.fit(U)
        t_init = time.perf_counter() - t0
        energies: list[float] = []
        e, b = sys_.energy_rhs(U, R)
        prev = e + (sys_.soft_energy(U, St) if St is not None else 0.0)
        converged = False
        k = 0
        t1 = time.perf_counter()
        for k in range(1, iterations + 1):
            U = sys_.solve(b, C, St)
            R = sys_.fit(U)
            e, b = sys_.energy_rhs(U, R)
            if St is not None:
                e += sys_.soft_energy(U, St)
            energies.append(e)
            if callback is not None:
                callback(k, U, e)
            if prev <= 0.0 or (prev - e) <= tol * prev:
                converged = True
                break
            prev = e
        else:
            k = iterations
        t_solve = time.perf_counter() - t1
        timings = {"init": t_init, "solve": t_solve, "per_iteration": t_solve / max(k, 1)}
        return DeformResult(U, energies, R, k, timings, converged, "als")


def deform(V, F, constrained, targets, weights: str = "uniform", iterations: int = 10, init="rest",
           method: Method = "als", tol: float = DEFAULT_TOL, **kwargs) -> DeformResult:
    """One-call form: ``Deformer(V, F, constrained, weights, **kwargs).solve(targets, ...)``."""
    return Deformer(V, F, constrained, weights, **kwargs).solve(targets, iterations=iterations, init=init, tol=tol, method=method)
