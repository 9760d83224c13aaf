"""Keyframe solves (paper §3, step 2): ALS from the subspace initial guess, batched over keyframes.

Each keyframe ``k`` is a static deformation whose rest shape is the ORIGINAL
frame ``k``; the handles listed at the keyframe get their targets, the others
are held where the original has them.  All keyframes share the constrained
set (the union of the handles), so with uniform weights every global step of
every keyframe uses the one factorization of the :class:`FrameSystem`
(multi-column solves).  A handle given a position without a rotation has its
rotation solved: its vertices move rigidly, ``u_k = c + R_h (v_k - ĉ)``, with
``R_k = R_h`` inside it, and after every local step ``R_h`` gets the exact
Procrustes update of the eq. (2) terms across the handle's boundary (the terms
inside a rigid handle vanish), so every step of the ALS is a block-coordinate
minimization.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..geometry import edge_weights
from ..rotations import fit_rotations
from ._kernels import covariance_batch
from .handles import target_positions
from .quality import folded_mask
from .reconstruct import FrameSystem
from .refine import repair_folds

__all__ = ["ALS_MOMENTUM", "KeyframeConstraints", "keyframe_constraints", "keyframe_signature", "als_keyframes", "solve_keyframes",
           "SUBSPACE_INIT_MAX_KEYFRAMES"]

#: heavy-ball factor of the keyframe ALS (:func:`als_keyframes`; 0: plain ALS, the default).  Plain ALS creeps:
#: on the horse / elephant / walker keyframes it is still ~1 % of the diagonal from its 40-iteration shape
#: after 10 iterations; with the local step taken at ``U_k + 0.7 (U_k - U_{k-1})`` (restarted where a step
#: turns back) 6 iterations reach a 5-7 % lower energy than 10 plain ones at 51-62 % of the CPU time, and 5
#: come within 0.07 % of the diagonal of the 10-plain shape at ~half of it (docs/benchmarks.md, "Keyframe
#: ALS").  It is off by default: with 0.7 and 6 iterations the elephant's default edit kept 1 folded triangle
#: beyond the input and the horse head edit's in-between lift dipped below its test's bound (the shapes
#: differ by ~0.3 % of the diagonal and the fold repair and rotation paths downstream react to that).
ALS_MOMENTUM = 0.0

#: keyframe solves of more keyframes than this start ALS from the linear solution instead of the
#: subspace one (each subspace solve builds its own control-mesh system; ALS converges from either)
SUBSPACE_INIT_MAX_KEYFRAMES = 16


@dataclass
class KeyframeConstraints:
    """Constraints of one keyframe on the constrained set of a :class:`FrameSystem`.

    Attributes
    ----------
    Uc : (k, 3) float64
        Initial positions of the constrained vertices (rotation identity for solved-rotation handles).
    anchors : list of (rows, ids, centroid, P, bi, bj, w)
        Solved-rotation handles: rows into ``Uc``, vertex ids, target centroid (3,), original
        positions (h, 3), the directed boundary edges ``bi -> bj`` (inside -> outside) and their weights.
    moves : bool
        False when every constrained vertex stays where the original has it (an identity keyframe).
    """

    Uc: np.ndarray
    anchors: list = field(default_factory=list)
    moves: bool = True


def keyframe_constraints(V, faces, con, rings, rows: dict, targets: dict, weights: str) -> KeyframeConstraints:
    """The constraints of one keyframe: where its handles go and, for a handle whose rotation is solved,
    its rim edges with their eq. (1) weights.

    Parameters
    ----------
    V : (n, 3) float64
        The original frame (the keyframe's rest shape).
    faces : (m, 3) int64
    con : (c,) int64
        The constrained vertices of the system; ``rows[name]`` a handle's rows of ``con``.
    rings : (indptr, indices)
        One-rings of the mesh.
    targets : dict of str to HandleTarget
    weights : {"uniform", "cotan"}
    """
    Uc = V[con].copy()
    anchors = []
    moves = False
    indptr, indices = rings
    Wk = None
    for name, t in targets.items():
        r = rows[name]
        P = V[con[r]]
        Q = target_positions(t, P)
        Uc[r] = Q
        if not np.array_equal(Q, P):
            moves = True
        if t.solves_rotation:
            ids = con[r]
            inside = np.zeros(V.shape[0], bool)
            inside[ids] = True
            cnt = indptr[ids + 1] - indptr[ids]
            bi = np.repeat(ids, cnt)
            bj = indices[np.repeat(indptr[ids] - (np.cumsum(cnt) - cnt), cnt) + np.arange(int(cnt.sum()))]
            keep = ~inside[bj]
            bi, bj = bi[keep], bj[keep]
            if weights == "uniform":
                w = np.ones(bi.size)
            else:
                if Wk is None:
                    Wk = edge_weights(V, faces, weights).tocsr()
                w = np.asarray(Wk[bi, bj]).ravel()
            anchors.append((r, ids, Q.mean(axis=0), P, bi, bj, w))
    return KeyframeConstraints(Uc, anchors, moves)


def _place_anchors(kc: KeyframeConstraints, Uc: np.ndarray, U: np.ndarray, V: np.ndarray, R: np.ndarray) -> None:
    """Exact rotation update of every solved-rotation handle; writes ``Uc`` rows and ``R`` of its vertices."""
    for rows, ids, c, P, bi, bj, w in kc.anchors:
        if bi.size == 0:
            continue
        c0 = P.mean(axis=0)
        # terms (i in h, j out): ||(u_j - c) - R_h (v_j - c0)||^2
        a1 = U[bj] - c
        b1 = V[bj] - c0
        # terms (j out, i in h) seen from j: ||R_h (v_i - c0) - (u_j - c + R_j (v_i - v_j))||^2
        a2 = U[bj] - c + np.einsum("kab,kb->ka", R[bj], V[bi] - V[bj])
        b2 = V[bi] - c0
        S = np.einsum("k,ka,kb->ab", w, a1, b1) + np.einsum("k,ka,kb->ab", w, a2, b2)
        Rh = fit_rotations(S[None])[0]
        Uc[rows] = c + (P - c0) @ Rh.T
        R[ids] = Rh


def als_keyframes(system: FrameSystem, Vk: np.ndarray, cons: list, U0: np.ndarray, iterations: int,
                  tol: float = 0.0, repair: bool = True, on_step: Callable | None = None,
                  momentum: float | None = None) -> tuple[np.ndarray, np.ndarray, list]:
    """Alternating least squares for several keyframes at once.

    Parameters
    ----------
    system : FrameSystem
    Vk : (B, n, 3) float64
        Original frames (rest shapes).
    cons : list of KeyframeConstraints
    U0 : (B, n, 3) float64
        Initial guesses (their constrained rows are replaced).
    iterations : int
    tol : float
        Stop early when the relative energy decrease of every keyframe falls below ``tol`` (0: never).
    repair : bool
        Finish with :func:`.refine.repair_folds` on keyframes with triangles turned over against the
        original frame (when ``iterations > 0``).
    on_step : callable, optional
        ``on_step()`` after each iteration and after the fold repair (progress for a caller that
        shows it; it does not change the result).
    momentum : float, optional
        Heavy-ball factor of the iterates (default :data:`ALS_MOMENTUM`, 0: plain ALS): every local step
        looks at ``U_k + momentum (U_k - U_{k-1})``, restarted where a step turns back (then the energy is no
        longer monotone, and a warm start does not continue a run: it lacks the previous step).

    Returns
    -------
    U : (B, n, 3) float64
    R : (B, n, 3, 3) float64
        The rotations of the last global step (those that reproduce ``U``), the ones propagated.
    energies : list of (B,) arrays
    """
    c = system.constrained
    Uc = np.stack([kc.Uc for kc in cons])
    U = U0.copy()
    U[:, c] = Uc
    energies = []
    beta = ALS_MOMENTUM if momentum is None else float(momentum)
    X, prev, step = U, None, None  # X: where the next local step looks (U extrapolated along the last step)
    for _ in range(int(iterations)):
        R = fit_rotations(_covariances(system, Vk, X))
        for b, kc in enumerate(cons):
            if kc.anchors:
                _place_anchors(kc, Uc[b], X[b], Vk[b], R[b])
        U = system.solve(Vk, R, Uc)
        if beta > 0:
            # heavy-ball extrapolation of the ALS iterates, restarted (per keyframe) where a step turns back
            # against the one before (the gradient-restart rule of O'Donoghue & Candes 2015): U itself is
            # always a global step's solution, from the rotations R that reproduce it
            new = U - prev if prev is not None else None
            if new is not None:
                go = np.full(len(U), beta)
                if step is not None:
                    go[np.einsum("bij,bij->b", new, step) < 0] = 0.0
                X = U + go[:, None, None] * new
                step = np.where(go[:, None, None] > 0, new, 0.0)
            else:
                X = U
            prev = U
        else:
            X = U
        if on_step is not None:
            on_step()
        e = system.distortion(Vk, U) if tol > 0 else None
        if e is not None:
            energies.append(e)
            if len(energies) > 1 and np.all(energies[-2] - e <= tol * np.maximum(energies[-2], 1e-300)):
                break
    if iterations <= 0:
        R = fit_rotations(_covariances(system, Vk, U))
        for b, kc in enumerate(cons):
            for rows, ids, *_ in kc.anchors:
                R[b, ids] = fit_rotations(_covariances(system, Vk[b:b + 1], U[b:b + 1])[0, ids].sum(axis=0)[None])[0]
    # else: the rotations of the last global step, so that reconstructing the keyframe from them
    # (as every other frame is) gives back exactly U: the edit propagates without a jump
    if iterations > 0 and repair:
        # ALS can settle where a few triangles turn over near a handle moved far (.refine.repair_folds);
        # the repaired keyframe keeps the rotations of its last global step (they reproduce it)
        U, R, _ = repair_folds(system, Vk, U, lambda rows, X: folded_mask(Vk[rows], X, system.F), R=R, near=True)
        if on_step is not None:
            on_step()
    return U, R, energies


def keyframe_signature(targets: dict, keyframe_method: str, keyframe_init: str, iterations: int) -> tuple:
    """What a keyframe's canonical solution depends on besides the system: its targets (bytes of every
    array) and the options of the keyframe solve.  A cached solution of another signature is stale."""
    items = []
    for name in sorted(targets):
        t = targets[name]
        items.append((name, None if t.translate is None else t.translate.tobytes(),
                      None if t.position is None else t.position.tobytes(),
                      None if t.rotation is None else t.rotation.tobytes()))
    return (tuple(items), keyframe_method, keyframe_init, iterations)


def solve_keyframes(system: FrameSystem, Vs: np.ndarray, frames, constraints: Callable, start: Callable,
                    keyframe_method: str, iterations: int, chunk: int, init: str = "method",
                    warm: dict | None = None, repair: bool = True, on_step: Callable | None = None) -> dict:
    """Solve keyframes ``frames`` of the sequence ``Vs (T, n, 3)``, ``chunk`` at a time; ``{frame: (U, R)}``.

    Parameters
    ----------
    constraints : callable
        ``constraints(frame)`` -> :class:`KeyframeConstraints`; a keyframe that moves nothing is the original.
    start : callable
        ``start(frames, cons)`` -> ``(U0, R0 or None)``, the one-shot solutions (:mod:`.keyframe_start`).
    keyframe_method : {"als", "subspace", "linear", "two_pass"}
        Not ``als``: the start is the solution (rotations fitted to it for ``linear``).
    init : {"method", "warm"}
        ``warm`` (ALS only): start from ``warm[frame]`` (a previous solution ``(n, 3)``) where there is one.
    repair : bool
        The ALS ends with the fold repair (:func:`als_keyframes`); ``False`` skips it (a drag's poses).
    on_step : callable, optional
        ``on_step(done, of)`` at the start (``done`` 0) and after each step of the solve — each
        batch's start (the one-shot solution), each ALS iteration and the fold repair — counted over
        all the batches.  Progress only: the result is the same without it.
    """
    out = {}
    todo = []
    for f in frames:
        kc = constraints(f)
        if not kc.moves:
            V = Vs[f]
            out[f] = (V.copy(), np.broadcast_to(np.eye(3), V.shape + (3,)).copy())
        else:
            todo.append((f, kc))
    warm = warm or {}
    batches = -(-len(todo) // chunk) if todo else 0
    per_als = int(iterations) + (1 if repair and iterations > 0 else 0) if keyframe_method == "als" else 0
    total = batches * (1 + per_als)
    done = [0]

    def step() -> None:
        done[0] += 1
        if on_step is not None:
            on_step(done[0], total)

    if on_step is not None and total:
        on_step(0, total)
    for s in range(0, len(todo), chunk):
        part = todo[s : s + chunk]
        fr = [f for f, _ in part]
        cons = [kc for _, kc in part]
        Vk = Vs[fr]
        if init == "warm":
            U0 = np.stack([warm[f] if f in warm else Vk[b] for b, f in enumerate(fr)])
            missing = [b for b, f in enumerate(fr) if f not in warm]
            if missing:
                U0[missing] = start([fr[b] for b in missing], [cons[b] for b in missing])[0]
        else:
            U0, R0 = start(fr, cons)
            if keyframe_method != "als":
                step()
                R0 = system.rotations(Vk, U0) if R0 is None or keyframe_method == "linear" else R0
                for b, f in enumerate(fr):
                    out[f] = (U0[b], R0[b])
                continue
        step()  # the start
        U, R, _ = als_keyframes(system, Vk, cons, U0, iterations, repair=repair, on_step=step)
        for b, f in enumerate(fr):
            out[f] = (U[b], R[b])
    return out


def _covariances(system: FrameSystem, Vk, U):
    if system.weights == "uniform":
        return system.covariances(system.matrices(Vk[0]), Vk, U)
    return np.stack([covariance_batch(system.weights_matrix(Vk[b]), Vk[b : b + 1], U[b : b + 1])[0]
                     for b in range(Vk.shape[0])])
