"""Refinement where it is needed (``solver.refine_target``, default :data:`REFINE_TARGET`).

After reconstruction, every edited in-between frame's distortion is estimated (eq. 2 on a sample of
one-rings, :func:`meshseq.spacetime.quality.sampled_distortion`) and compared with the keyframes'
largest.  A frame above ``target`` times that gets ALS iterations (handles held; warm-started from
its reconstruction, whose rotations are the propagated ones), as many as its excess asks for at the
convergence rate measured on the real sequences (about 13 % less distortion per iteration), at most
:data:`REFINE_MAX`.  So that a refined frame does not stand out from its unrefined neighbours (jitter),
the counts are spread in time: a frame gets at least ``k_s - RAMP * |s - t|`` iterations for every
frame ``s`` that needed ``k_s``.  Frames already within the target cost one distortion estimate.

Fold repair of keyframes (:func:`repair_folds`, last step of the keyframe solves): ALS from a linear start
settles, near a handle moved far, into local minima of eq. (2) where a few triangles turn over (crane, hand
raised 0.25: 21 at the wrist; more iterations or a gradual move of the handle make it worse, 29 after 100
iterations).  There the fitted rotations change abruptly from one vertex to the next.  The rotations of the
vertices within :data:`FOLD_RING` rings of the folds are smoothed (:data:`FOLD_PASSES` passes of one-ring
averaging projected on SO(3)) and the keyframe is solved again with its handles held, up to
:data:`FOLD_ROUNDS` times until :data:`FOLD_PATIENCE` rounds in a row remove no fold; it keeps its round with
the fewest folds and the rotations of that global step (they reproduce it, so the edit propagates without a
jump).  Measured on the crane keyframe 60: 21 folds -> 0 in 5 rounds, distortion 1.88e-3 -> 1.62e-3.
Then (``near=True``, the keyframe solves) the same rounds on the *near folds*, triangles turned more than
``arccos NEAR_COS`` but less than 90 degrees from the input's, with the rotations smoothed within
:data:`NEAR_RING` ring(s) (:data:`NEAR_PASSES` averages); a round is kept only when it removes near folds and
adds no fold.  An in-between frame carries the keyframe's rotations in its own local frames, so a triangle a
keyframe leaves at 80 - 89 degrees tips over in its neighbours: on the crane (keyframe 60's wrist slivers,
frames 0 - 59 holding its edit) 42 near folds -> 5, and the in-between folds the local repair then finds
385 -> 155 (its CPU about halved).

Fold repair of in-between frames (:class:`LocalRepair`, last step of the refinement), on the folds beyond the
input's (not degenerate in the input, not flipped by the input itself within ``quality.UNSTABLE_WINDOW``
frames).  Folds whose :data:`FOLD_RING` neighbourhoods touch form a site; its frames (those with one of its
folds, widened by :data:`FOLD_WINDOW`, edited frames only, split into runs) are repaired together around the
site's folds: every round fits the rotations on a patch (the folds' :data:`FOLD_RING` rings, plus
:data:`PATCH_MARGIN`) and solves eq. (1) on the patch only, the rest of the frame held (uniform weights: one
small factorization per patch, shared by its frames): a local ALS iteration.  (The rotations are not smoothed
over the region, as the keyframe repair does: measured on the four bench_quality edits, smoothing them with
40 one-ring averages undid no fold that the plain iterations leave, and it cost the crane in-between/key
1.02 -> 1.27 and p99 stretch 0.165 -> 0.217, plus the averaging operator of every patch.)  Every frame of the run goes through the same rounds, so that
neighbours move together; a frame keeps every round that adds no fold to it.  After :data:`FOLD_PATIENCE`
rounds without progress the edges of the triangles folded so far weigh :data:`FOLD_STIFF` times more (then
100, 1000, ...: stiff, they keep their rest shape, which undoes cap triangles and slivers that smoothing
alone leaves: horse face 11499, elephant face 83942) and the patch grows (one ring more, twice the
margin), at most :data:`FOLD_GROW` times, at most :data:`FOLD_ROUNDS_LOCAL` rounds.  Measured on the
pre-repair states of the four bench_quality edits: crane 358 folds beyond the input's over 121 frames -> 0
(the former whole-frame rounds: 26 left), horse 2 -> 0, elephant 1 -> 0; the module's constants are read
when the repair runs.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..rotations import fit_rotations
from .quality import UNSTABLE_WINDOW, _face_normals, _min_area2, folded_mask, sampled_distortion

__all__ = ["iteration_counts", "repair_folds", "repair_frames", "LocalRepair", "REFINE_TARGET", "REFINE_MAX", "RAMP", "FOLD_RING",
           "FOLD_PASSES", "FOLD_ROUNDS", "FOLD_ROUNDS_LOCAL", "FOLD_GROW", "FOLD_STIFF", "PATCH_MARGIN"]

#: in-between frames are refined down towards this multiple of the keyframes' largest distortion
REFINE_TARGET = 1.2
#: at most this many ALS iterations per frame
REFINE_MAX = 8
#: iterations lost per frame of distance from a frame that needed them
RAMP = 2
#: fold repair: rotations are smoothed within this many rings of a folded triangle's vertices
FOLD_RING = 3
#: fold repair: one-ring averaging passes of the rotations per round
FOLD_PASSES = 10
#: fold repair: at most this many smoothing + solve rounds per frame
FOLD_ROUNDS = 6
#: fold repair: stop after this many rounds in a row that removed no fold
FOLD_PATIENCE = 2
#: fold repair of a sequence: a frame within this many frames of a folded one is smoothed with it
FOLD_WINDOW = 3
#: local fold repair: the patch solved reaches this many rings beyond the folds' FOLD_RING rings (the rest of the
#: frame is held)
PATCH_MARGIN = 3
#: local fold repair: at most this many rounds per group of frames
FOLD_ROUNDS_LOCAL = 30
#: local fold repair: the patch's core grows by one ring after FOLD_PATIENCE rounds without progress,
#: at most this many times
FOLD_GROW = 4
#: local fold repair: the edges of the folded triangles and their neighbours weigh this many times more in
#: the patch solve (times this again each time the patch grows): stiffer, they keep their rest shape
FOLD_STIFF = 10.0
#: local fold repair: patch factorizations kept (uniform weights: one per patch, shared by its frames)
PATCH_CACHE = 16
#: keyframe fold repair (``near=True``): a triangle turned further than arccos of this from the input's is a near fold
NEAR_COS = 0.3
#: near folds: rotations smoothed within this many rings of them, this many one-ring averages per round (measured
#: on the crane keyframe 60, rings 1 - 5 x passes 2 - 30: 42 near folds -> 4 with 1 ring and 30 passes, none with
#: 3 rings or more, and no fold in any)
NEAR_RING = 1
NEAR_PASSES = 30
#: distortion kept per ALS iteration (measured: cow, horse, crane in-between frames, 0.85 - 0.9)
RATE = 0.87


def iteration_counts(d: np.ndarray, frames: np.ndarray, limit: float, T: int, kmax: int = REFINE_MAX) -> np.ndarray:
    """ALS iterations ``(T,)`` for frames ``frames`` with estimated distortions ``d`` (the rest 0), spread
    over neighbours by :data:`RAMP`; ``limit`` is the distortion aimed at."""
    need = np.zeros(T, np.int64)
    if limit <= 0:
        return need
    with np.errstate(divide="ignore"):
        k = np.ceil(np.log(np.maximum(d, 1e-300) / limit) / np.log(1.0 / RATE))
    need[frames] = np.clip(np.where(d > limit, k, 0), 0, kmax).astype(np.int64)
    out = need.copy()
    for s in np.flatnonzero(need):
        reach = int(need[s] // RAMP)
        lo, hi = max(0, s - reach), min(T, s + reach + 1)
        t = np.arange(lo, hi)
        out[lo:hi] = np.maximum(out[lo:hi], need[s] - RAMP * np.abs(t - s))
    keep = np.zeros(T, bool)
    keep[frames] = True
    return np.where(keep, out, 0)


def refine_where_needed(system, Vs: np.ndarray, out: np.ndarray, todo: np.ndarray, key_frames: np.ndarray,
                        target: float, step: int, sample_ids: np.ndarray, estimates: np.ndarray | None = None,
                        on_step=None) -> dict:
    """Refine frames of ``out`` in place; returns ``{"iterations": (T,) counts, "limit": distortion aimed at,
    "fold_repaired": frames changed by the fold repair, "folds_left": (T,), "repair_seconds": its wall time}``.

    ``estimates (T,)``: the sampled distortions of every frame when the caller has them already (the
    report's quality accumulator measures them on the same sample).  ``on_step(stage, done, total)``,
    if given, is called as the work goes: ``"refinement"`` with frames measured and refined so far,
    then ``"fold repair"`` with chunks checked and fold sites repaired (a progress display)."""
    note = on_step if on_step is not None else (lambda stage, done, total: None)
    T = Vs.shape[0]
    rings = system.rings
    if estimates is not None:
        dk = float(estimates[key_frames].max()) if len(key_frames) else 0.0
        d = estimates[todo]
    else:
        dk = float(sampled_distortion(Vs[key_frames], out[key_frames], rings, sample_ids).max()) if len(key_frames) else 0.0
        d = np.empty(todo.size)
        for s in range(0, todo.size, step):
            note("refinement", s, todo.size)
            ts = todo[s : s + step]
            d[s : s + ts.size] = sampled_distortion(Vs[ts], out[ts], rings, sample_ids)
    limit = target * dk
    its = iteration_counts(d, todo, limit, T)
    n_refine, n_done = int((its > 0).sum()), 0
    note("refinement", 0, n_refine)
    for k in np.unique(its[its > 0]):
        fr = np.flatnonzero(its == k)
        for s in range(0, fr.size, step):
            ts = fr[s : s + step]
            out[ts] = system.refine(Vs[ts], out[ts], int(k))
            n_done += ts.size
            note("refinement", n_done, n_refine)
    t0 = time.perf_counter()
    repaired, left = repair_frames(system, Vs, out, np.asarray(todo, np.int64), step, note)
    # a repaired frame counts as refined (the report's refined_frames; the caller measures it again)
    its[repaired] = np.maximum(its[repaired], 1)
    return {"iterations": its, "limit": limit, "fold_repaired": repaired, "folds_left": left,
            "repair_seconds": time.perf_counter() - t0}


def _ring_matrix(rings, n: int) -> sp.csr_matrix:
    """One-ring adjacency plus the identity, ``(n, n)`` csr of ones."""
    indptr, indices = rings
    A = sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(n, n))
    return (A + sp.eye(n, format="csr")).tocsr()


def repair_folds(system, Vs: np.ndarray, Us: np.ndarray, folds, R: np.ndarray | None = None,
                 rounds: int | None = None, ring: int | None = None,
                 near: bool = False) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Unfold frames ``Us (B, n, 3)`` (rest ``Vs``) by smoothing their rotations near folded triangles.

    ``folds(rows, U) -> (len(rows), m) bool`` marks the folded triangles of frames ``rows`` given their
    positions ``U``; ``R (B, n, 3, 3)``: rotations that reproduce ``Us`` (kept for frames left as they are).
    ``ring``: rings of smoothing around a fold.  Each frame keeps its own best round (the keyframe solves;
    in-between frames go to :class:`LocalRepair`, whose frames move together).
    Returns ``(U, R, folds_left)``: new arrays (``R`` None when it was), the rotations of each frame's last
    global step, and the folded triangles left per frame.  Constrained vertices stay where ``Us`` has them."""
    # read at call time, so that setting the module constants takes effect
    rounds = FOLD_ROUNDS if rounds is None else rounds
    ring = FOLD_RING if ring is None else ring
    U = Us.copy()
    R = None if R is None else R.copy()
    B, n = U.shape[:2]
    con = system.constrained
    mask = folds(np.arange(B), U)
    best = mask.sum(axis=1)
    rows = np.flatnonzero(best)
    if (rows.size == 0 and not near) or rounds <= 0:
        return U, R, best
    A = _ring_matrix(system.rings, n)
    if rows.size:
        U, R, best = _smooth_rounds(system, Vs, U, R, folds, best, mask, rows, rounds, ring, A)
    if near:
        U, R = _near_rounds(system, Vs, U, R, folds, best, rounds, ring, A)
    return U, R, best


def _near_mask(system, Vs: np.ndarray, rows: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``(len(rows), m)`` bool: triangles turned more than ``arccos NEAR_COS`` but less than 90 degrees from the
    input's (not degenerate in it)."""
    F = system.F
    Ni, No = _face_normals(Vs[rows], F), _face_normals(X, F)
    ai, ao = np.einsum("bfi,bfi->bf", Ni, Ni), np.einsum("bfi,bfi->bf", No, No)
    dot = np.einsum("bfi,bfi->bf", Ni, No)
    # folded ones (dot < 0) are the fold rounds' (or the input's own: a keyframe keeps those it cannot undo)
    return (ai > _min_area2(Vs)) & (dot >= 0) & (dot < NEAR_COS * np.sqrt(ai * ao))


def _smooth_region(Rb, mask_b, F, A, ring, n, passes):
    m = np.zeros(n)
    m[F[mask_b].ravel()] = 1.0
    for _ in range(ring):
        m = A @ m
    reg = np.flatnonzero(m)
    if reg.size:
        Ar = A[reg]
        for _ in range(passes):
            Rb[reg] = fit_rotations((Ar @ Rb.reshape(n, 9)).reshape(-1, 3, 3))


def _near_rounds(system, Vs, U, R, folds, best, rounds, ring, A):
    """Rounds of :func:`repair_folds` on the triangles nearly turned over (``arccos NEAR_COS``): a frame keeps
    a round only when it has no more folds than before and fewer near folds (in-between frames that carry the
    keyframe's rotations in their own local frames would tip them over)."""
    B, n = U.shape[:2]
    con = system.constrained
    allr = np.arange(B)
    near = _near_mask(system, Vs, allr, U)
    nbest = near.sum(axis=1)
    rows = np.flatnonzero(nbest)
    if rows.size == 0:
        return U, R
    cur, cur_mask = U[rows], near[rows]
    stall = np.zeros(rows.size, np.int64)
    for _ in range(int(rounds)):
        Rr = system.rotations(Vs[rows], cur)
        for b in range(rows.size):
            _smooth_region(Rr[b], cur_mask[b], system.F, A, NEAR_RING, n, NEAR_PASSES)
        cur = system.solve(Vs[rows], Rr, cur[:, con])
        f = folds(rows, cur).sum(axis=1)
        now = _near_mask(system, Vs, rows, cur)
        cnt = now.sum(axis=1)
        before = nbest[rows].copy()
        better = (f <= best[rows]) & (cnt < before)
        U[rows[better]] = cur[better]
        if R is not None:
            R[rows[better]] = Rr[better]
        nbest[rows[better]] = cnt[better]
        best[rows[better]] = f[better]
        stall = np.where(better, 0, stall + 1)
        left = (cnt > 0) & (stall < FOLD_PATIENCE)
        if not left.any():
            break
        rows, cur, cur_mask, stall = rows[left], cur[left], now[left], stall[left]
    return U, R


def _smooth_rounds(system, Vs, U, R, folds, best, mask, rows, rounds, ring, A):
    B, n = U.shape[:2]
    con = system.constrained
    F = system.F
    cur = U[rows]
    cur_mask = mask[rows]
    stall = np.zeros(rows.size, np.int64)
    for _ in range(int(rounds)):
        Rr = system.rotations(Vs[rows], cur)
        for b in range(rows.size):
            m = np.zeros(n)
            m[F[cur_mask[b]].ravel()] = 1.0
            for _ in range(ring):
                m = A @ m
            reg = np.flatnonzero(m)
            if reg.size == 0:
                continue
            Rb, Ar = Rr[b], A[reg]
            for _ in range(FOLD_PASSES):
                Rb[reg] = fit_rotations((Ar @ Rb.reshape(n, 9)).reshape(-1, 3, 3))
        cur = system.solve(Vs[rows], Rr, cur[:, con])
        now = folds(rows, cur)
        cnt = now.sum(axis=1)
        before = best[rows].copy()
        better = cnt < before  # each keyframe keeps its own best round
        U[rows[better]] = cur[better]
        if R is not None:
            R[rows[better]] = Rr[better]
        best[rows[better]] = cnt[better]
        # stop after FOLD_PATIENCE rounds in a row that removed no fold (e.g. a triangle the input itself
        # folds against its neighbours); a flat round is often followed by progress (crane: 21, 3, 3, 1, 1, 0)
        stall = np.where(cnt < before, 0, stall + 1)
        left = (cnt > 0) & (stall < FOLD_PATIENCE)
        if not left.any():
            break
        rows, cur, cur_mask, stall = rows[left], cur[left], now[left], stall[left]
    return U, R, best


# ---------------------------------------------------------------------------------------------- local repair
def _normals(X: np.ndarray, Fs: np.ndarray) -> np.ndarray:
    """Doubled-area normals of triangles ``Fs (k, 3)`` at positions ``X (n, 3)``."""
    a = X[Fs[:, 0]]
    e, f = X[Fs[:, 1]] - a, X[Fs[:, 2]] - a
    out = np.empty_like(e)
    out[:, 0] = e[:, 1] * f[:, 2] - e[:, 2] * f[:, 1]
    out[:, 1] = e[:, 2] * f[:, 0] - e[:, 0] * f[:, 2]
    out[:, 2] = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    return out


class _Layout:
    """A patch around seed vertices: the free vertices solved ``P`` (ids;
    ``pm`` as a mask), the vertices ``Q`` whose rotations are fitted (the patch and two rings around it) and
    the triangles ``faces`` checked for folds; the weight-dependent parts per frame (uniform: one for all)."""

    def __init__(self, rep: "LocalRepair", sm: np.ndarray, ring: int, margin: int):
        region = rep.dilate(sm, ring) & rep.free
        self.pm = rep.dilate(region, margin) & rep.free
        self.P = np.flatnonzero(self.pm)
        self.Q = np.flatnonzero(rep.dilate(self.pm, 2))
        self.pq = np.searchsorted(self.Q, self.P)
        #: P-local index of each vertex of Q (-1: not in P)
        self.qp = np.full(self.Q.size, -1, np.int64)
        self.qp[self.pq] = np.arange(self.P.size)
        self.faces = rep.faces_of(rep.dilate(self.pm, 1))
        self.Fs = rep.F[self.faces]
        self.rep = rep
        self._w: dict = {}
        self._fac: dict = {}
        self._input: dict = {}
        self._rest: dict = {}

    def rest(self, t: int):
        """The rest-shape edge vectors of frame ``t`` the rounds reuse: ``w_ij (v_j - v_i)`` on the rows of ``Q``
        (the covariances of :meth:`LocalRepair.rotations`) and ``v_i - v_j`` on the rows of ``P`` (the
        right-hand side of :meth:`LocalRepair.solve`); cached per frame (a run's frames go through every round)."""
        hit = self._rest.get(t)
        if hit is None:
            V = self.rep.Vs[t]
            (_, i, j, w), (_, iq, jq, _) = self.weights(t)
            hit = self._rest[t] = (w[:, None] * (V[j] - V[i]), V[self.Q[iq]] - V[self.Q[jq]])
        return hit

    def folds(self, t: int, X: np.ndarray) -> np.ndarray:
        """``(len(faces),)`` bool: the triangles of ``faces`` folded at frame ``t`` in ``X (n, 3)`` against the
        input (``n_in · n_out < 0``), less those degenerate in the input or that it flips itself within
        ``quality.UNSTABLE_WINDOW`` frames (as ``quality.folded_faces`` and its ``beyond_input``)."""
        hit = self._input.get(t)
        Fs = self.Fs
        if hit is None:
            Vs = self.rep.Vs
            ni = _normals(Vs[t], Fs)
            ok = np.einsum("fi,fi->f", ni, ni) > self.rep.min_area2
            for d in range(1, UNSTABLE_WINDOW + 1):
                for u in (t - d, t + d):
                    if 0 <= u < Vs.shape[0]:
                        ok &= np.einsum("fi,fi->f", ni, _normals(Vs[u], Fs)) >= 0
            hit = self._input[t] = (ni, ok)
        ni, ok = hit
        return ok & (np.einsum("fi,fi->f", ni, _normals(X, Fs)) < 0)

    def weights(self, t: int):
        """The rows of ``W`` at frame ``t`` as ``(row starts, row (local), column (Q-local), weight)``: of ``Q``
        (rows and columns as vertex ids), and of ``P`` (rows and columns ``Q``-local)."""
        sys_ = self.rep.system
        key = None if sys_.weights == "uniform" else t
        hit = self._w.get(key)
        if hit is None:
            W = sys_.weights_matrix(self.rep.Vs[t]).tocsr()
            Wq = W[self.Q]
            rows = np.repeat(np.arange(self.Q.size), np.diff(Wq.indptr))
            q = (Wq.indptr[:-1].copy(), self.Q[rows], Wq.indices.copy(), Wq.data.copy())
            Wp = W[self.P]
            prow = np.repeat(np.arange(self.P.size), np.diff(Wp.indptr))
            hit = (q, (Wp.indptr[:-1].copy(), self.pq[prow], np.searchsorted(self.Q, Wp.indices), Wp.data.copy()))
            if key is None or len(self._w) < 2:
                self._w[key] = hit
        return hit

    def factor(self, t: int, stiff: np.ndarray | None, kappa: float):
        """A solver of ``L_PP`` at frame ``t`` with the edges of triangles ``stiff`` weighted ``kappa`` times
        more, and those weights ``(|P| rows data)`` (cached per stiff set; cotan: per frame)."""
        sys_ = self.rep.system
        skey = None if stiff is None or kappa == 1.0 else (hash(stiff.tobytes()), stiff.size, kappa)
        key = (None if sys_.weights == "uniform" else t, skey)
        hit = self._fac.get(key)
        if hit is None:
            _, (start, iq, jq, w) = self.weights(t)
            prow = np.repeat(np.arange(self.P.size), np.diff(np.append(start, w.size)))
            if skey is not None:  # stiffened weights on the entries of W_P that are edges of ``stiff``
                w = w * (1.0 + (kappa - 1.0) * self.rep.is_edge_of(stiff, self.P[prow], self.Q[jq]))
            # L_PP = diag(row sums of W_P) - W_PP, assembled on the patch's own numbering (no n x n matrices)
            inP = self.qp[jq] >= 0
            m = self.P.size
            d = np.bincount(prow, weights=w, minlength=m)
            ar = np.arange(m)
            Lpp = sp.csc_matrix((np.concatenate([d, -w[inP]]), (np.concatenate([ar, prow[inP]]),
                                                                 np.concatenate([ar, self.qp[jq][inP]]))), shape=(m, m))
            # the held neighbours' weights, columns Q-local (they multiply U[Q])
            Wh = sp.csr_matrix((np.where(inP, 0.0, w), jq, np.append(start, w.size)), shape=(m, self.Q.size))
            hit = (spla.factorized(Lpp), w, Wh)
            self.rep.n_factors += 1
            self._fac[key] = hit
            while len(self._fac) > PATCH_CACHE:
                self._fac.pop(next(iter(self._fac)))
        return hit


class LocalRepair:
    """Fold repair on patches around the folds, the rest of each frame held (see the module docstring)."""

    def __init__(self, system, Vs: np.ndarray):
        self.system, self.Vs = system, Vs
        self.min_area2 = _min_area2(Vs)
        self.n = system.n
        self.F = system.F
        self.A = _ring_matrix(system.rings, self.n)
        m = self.F.shape[0]
        self.FV = sp.csr_matrix((np.ones(3 * m), self.F.ravel(), np.arange(0, 3 * m + 1, 3)), shape=(m, self.n))
        self.free = np.ones(self.n, bool)
        self.free[system.constrained] = False
        #: patch solves and patch factorizations made
        self.n_solves = self.n_factors = 0

    def dilate(self, mask: np.ndarray, k: int) -> np.ndarray:
        x = mask.astype(np.float64)
        for _ in range(k):
            x = self.A @ x
        return x > 0

    def faces_of(self, vmask: np.ndarray) -> np.ndarray:
        """Triangles with a vertex in ``vmask``."""
        return np.flatnonzero(self.FV @ vmask.astype(np.float64) > 0)

    def is_edge_of(self, faces: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(len(a),)`` 0/1: whether the vertex pairs ``(a, b)`` are edges of triangles ``faces`` (either direction)."""
        Fs = self.F[faces]
        i = np.concatenate([Fs[:, 0], Fs[:, 1], Fs[:, 2]])
        j = np.concatenate([Fs[:, 1], Fs[:, 2], Fs[:, 0]])
        n = np.int64(self.n)
        keys = np.minimum(i, j) * n + np.maximum(i, j)
        return np.isin(np.minimum(a, b) * n + np.maximum(a, b), keys).astype(np.float64)

    def rotations(self, lay: _Layout, t: int, U: np.ndarray) -> np.ndarray:
        """``(|Q|, 3, 3)``: rotations fitted to ``U`` at frame ``t`` on ``lay.Q`` (the local step of ALS)."""
        (start, i, j, _), _ = lay.weights(t)
        wEV = lay.rest(t)[0]
        EU = U[j] - U[i]
        S = np.add.reduceat(EU[:, :, None] * wEV[:, None, :], start, axis=0)
        return fit_rotations(S)

    def solve(self, lay: _Layout, t: int, U: np.ndarray, R: np.ndarray, stiff=None, kappa: float = 1.0) -> np.ndarray:
        """Frame ``t``'s positions ``U`` with the patch solved (in place) for rotations ``R`` (on ``lay.Q``),
        every other vertex held; the edges of triangles ``stiff`` weigh ``kappa`` times more."""
        _, (start, iq, jq, _) = lay.weights(t)
        solve, w, Wh = lay.factor(t, stiff, kappa)
        P = lay.P
        # L_PP u_P = b_P + W_PH u_H: b_i = sum_j w_ij/2 (R_i + R_j)(v_i - v_j), H the held neighbours
        rb = np.einsum("kab,kb->ka", R[iq] + R[jq], lay.rest(t)[1])
        b = np.add.reduceat((0.5 * w)[:, None] * rb, start, axis=0) + Wh @ U[lay.Q]
        U[P] = solve(b)
        self.n_solves += 1
        return U

    def repair(self, frames: np.ndarray, U: np.ndarray, seeds: np.ndarray):
        """Repair a group of frames ``frames`` (positions ``U (B, n, 3)``, changed in place) around the seed
        triangles ``seeds`` (ids).  Every frame of the group goes through the same rounds (neighbours move
        together) until none has a fold left; a frame keeps every round that does not add folds to it.
        Returns the folds left per frame (on the patch's triangles)."""
        sm = np.zeros(self.n, bool)
        sm[self.F[seeds].ravel()] = True
        cur = U.copy()
        ring, kappa, margin = FOLD_RING, 1.0, PATCH_MARGIN
        lay = _Layout(self, sm, ring, margin)
        if lay.P.size == 0:  # every vertex around the folds is a handle: nothing to move
            return np.array([int(lay.folds(int(t), U[b]).sum()) for b, t in enumerate(frames)])
        now = [lay.folds(int(t), U[b]) for b, t in enumerate(frames)]
        best = np.array([int(x.sum()) for x in now])
        # per frame, the triangles folded at some round: stiffened once the plain iterations stall
        stiff = [lay.faces[x] for x in now]
        stall = 0
        cnt = best.copy()
        for _ in range(FOLD_ROUNDS_LOCAL):
            # frames go on while a frame within FOLD_WINDOW of them has folds left (a long run whose folds
            # are undone in part stops there; neighbours within the window still move together)
            act = best > 0
            for d in range(1, FOLD_WINDOW + 1):
                act[d:] |= best[:-d] > 0
                act[:-d] |= best[d:] > 0
            for b, t in enumerate(frames):
                if not act[b]:
                    continue
                t = int(t)
                R = self.rotations(lay, t, cur[b])
                cur[b] = self.solve(lay, t, cur[b], R, stiff[b] if stiff[b].size else None, kappa)
                x = lay.folds(t, cur[b])
                cnt[b] = int(x.sum())
                if cnt[b]:
                    stiff[b] = np.union1d(stiff[b], lay.faces[x])
            # a frame takes every round that does not add folds to it (its neighbours in time, without
            # folds of their own, move with it)
            take = (cnt <= best) & act
            U[take] = cur[take]
            stall = 0 if cnt[take].sum() < best[take].sum() else stall + 1
            best = np.where(take, cnt, best)
            if not best.any():
                break
            if stall >= FOLD_PATIENCE:
                # the folded triangles stiffer, a wider patch (from the current state)
                if ring >= FOLD_RING + FOLD_GROW:
                    break
                ring, kappa, margin = ring + 1, kappa * FOLD_STIFF, 2 * margin
                grown = _Layout(self, sm, ring, margin)
                if grown.P.size == 0:
                    break
                lay, stall = grown, 0
        return best


def repair_frames(system, Vs: np.ndarray, out: np.ndarray, frames: np.ndarray, step: int, note=None):
    """The local fold repair (:class:`LocalRepair`) of ``frames`` of ``out`` (in place), ``step`` frames checked
    at a time: ``(changed, left)``, the frames it changed and ``(T,)`` the folds beyond the input's it left.
    ``note(stage, done, total)``, if given, hears ``"fold check"`` / ``"fold repair"`` progress.  The in-between
    frames' step of :func:`refine_where_needed`; the §4 modes run it on their keyframes too."""
    note = note if note is not None else (lambda stage, done, total: None)
    F = system.F
    T, m = Vs.shape[0], F.shape[0]
    frames = np.asarray(frames, np.int64)
    left = np.zeros(T, np.int64)

    def beyond(t, fm_faces):
        """Of the folded triangles ``fm_faces`` (ids) at frame ``t``, those the input does not flip nearby."""
        if fm_faces.size == 0:
            return fm_faces
        # quality.unstable_faces on these few triangles, in numpy (its parallel kernel: ~2 ms a call)
        Fs = F[fm_faces]
        ni = _normals(Vs[t], Fs)
        ok = np.ones(fm_faces.size, bool)
        for d in range(1, UNSTABLE_WINDOW + 1):
            for u in (t - d, t + d):
                if 0 <= u < T:
                    ok &= np.einsum("fi,fi->f", ni, _normals(Vs[u], Fs)) >= 0
        return fm_faces[ok]

    folded = {}
    for s in range(0, frames.size, step):
        note("fold check", s, frames.size)
        ts = frames[s : s + step]
        fm = folded_mask(Vs[ts], out[ts], F)
        for r in np.flatnonzero(fm.any(axis=1)):
            b = beyond(int(ts[r]), np.flatnonzero(fm[r]))
            if b.size:
                folded[int(ts[r])] = b
    if not folded:
        return np.zeros(0, np.int64), left
    hit = np.zeros(T, bool)
    hit[frames] = True
    rep = LocalRepair(system, Vs)
    changed = []
    events = _events(rep, folded, hit)
    for i, (g, seeds) in enumerate(events):
        note("fold repair", i, len(events))
        U = out[g].copy()
        cnt = rep.repair(g, U, seeds)
        diff = np.any(U != out[g], axis=(1, 2))
        out[g[diff]] = U[diff]
        changed.append(g[diff])
        left[g] += cnt  # sites are disjoint sets of triangles
    note("fold repair", len(events), len(events))
    return np.unique(np.concatenate(changed)), left


def _events(rep: LocalRepair, folded: dict, hit: np.ndarray):
    """The repair's units of work: ``(frames, seed triangles)`` per fold site and run of frames.

    Folded triangles whose :data:`FOLD_RING` neighbourhoods touch (over all frames) form one site; a site's
    frames are those with one of its folds, widened by :data:`FOLD_WINDOW` (edited frames ``hit`` only)
    and split into runs; a run's seeds are the site's folds within the window of its frames."""
    from scipy.sparse.csgraph import connected_components

    T = hit.size
    uf = np.unique(np.concatenate(list(folded.values())))
    n = rep.n
    # vertices within FOLD_RING rings of each folded triangle, as rows of a sparse matrix
    X = sp.csr_matrix((np.ones(3 * uf.size), rep.F[uf].ravel(), np.arange(0, 3 * uf.size + 1, 3)), shape=(uf.size, n))
    for _ in range(FOLD_RING):
        X = X @ rep.A
    X.data[:] = 1.0
    _, site = connected_components((X @ X.T).tocsr(), directed=False)
    pos = {int(f): k for k, f in enumerate(uf)}
    out = []
    for c in np.unique(site):
        mine = np.zeros(T, bool)
        per = {}
        for t, fs in folded.items():
            sel = fs[site[[pos[int(f)] for f in fs]] == c]
            if sel.size:
                mine[t] = True
                per[t] = sel
        near = mine.copy()
        for d in range(1, FOLD_WINDOW + 1):
            near[d:] |= mine[:-d]
            near[:-d] |= mine[d:]
        idx = np.flatnonzero(near & hit)
        if idx.size == 0:
            continue
        for g in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
            src = [t for t in per if np.abs(g - t).min() <= FOLD_WINDOW]
            out.append((g, np.unique(np.concatenate([per[t] for t in src]))))
    return out
