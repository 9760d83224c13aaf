"""Fold-free maps on the target surface: global untangling of a remeshed surface, kept on the target.

A map's points lie on the target surface; a remeshed triangle is *folded* when its normal faces
against the target triangles under its vertices (:func:`~meshseq.correspond.untangle.folded_faces`).
Here every free point moves along the target surface to lower one energy over all triangles, measured
in the plane of each triangle's target normal ``n_f`` (the sum of the unit normals of the target
triangles under its three vertices, the fold test's reference):

    E = Σ_f a_f · (‖J_f‖² + λ (det J_f² + 1)) / χ(det J_f, ε),     χ(D, ε) = (D + √(ε² + D²)) / 2,

``J_f`` the 2×2 Jacobian from the reference triangle (the source's, scaled to the target's area) to
the remeshed triangle projected on that plane, ``a_f`` the reference triangle's area.  (Measuring the
shape in 3D instead, so that a triangle standing across the plane pays for its length, slowed the
untangling: 11 folds left after 32 rounds on horse -> elephant against 1; long edges are capped by a
guard instead, below.)  This is the untangling
energy of Garanzha et al. 2021 ("Foldover-free maps in 50 lines of code"): for ε → 0 it is infinite on
a folded triangle, and ε is lowered only as fast as the smallest ``det J`` allows, so the minimizer
passes through folds to an untangled map; the same energy then evens out the distortion (stretched
triangles shrink, which is what keeps long edges from bridging concavities of the target).

The points are the unknowns in their tangent planes (two coordinates each; markers fixed): an L-BFGS
run with the planes and the ``n_f`` frozen, then every moved point goes back onto the target surface
(exact closest points, on a triangle facing like the point's previous one where the plain closest point
would jump to the other side of a thin part), then the planes, normals and ε are updated.  An outer
round whose reprojection would add folds has its step halved (a line search on the injectivity).

With other frames of the target (``frames``), a second phase untangles the map in all of them: the map
carries one set of barycentric coordinates to every frame, and a triangle made at the map's frame flips
where the target bends under it.  The triangles folded in any frame (and a few rings) move, with the
same energy added for each pair of a triangle and a frame where it is folded or nearly so, its points
carried to that frame by the affine maps of their target triangles.
"""

from __future__ import annotations

import time

import numpy as np

from ..geometry import adjacency_matrix, face_normals, vertex_normals
from .closest import SurfaceLocator, point_triangle
from .untangle import folded_faces

__all__ = ["untangle_surface", "untangle_restart", "surface_energy", "ROUNDS", "LAMBDA", "RESTART_ROUNDS"]

#: outer rounds (L-BFGS + reprojection) at most
ROUNDS = 40
#: L-BFGS iterations per round
INNER = 200
#: first rounds that move every free point (then only the folds and RINGS rings around them)
GLOBAL_ROUNDS = 4
#: rings of neighbours moved with the folded triangles after the global rounds
RINGS = 6
#: while folds remain, ε shrinks at most by this factor per round (the barrier stays passable)
EPS_DECAY = 0.5
#: how far (relative to the target's diagonal) a marker at a fold may slide from its target vertex (issue #14's
#: bar: 0.5 %).  Off by default: a marker reset after the step spoils the step of its neighbours (on
#: horse -> elephant 1e-3 left 395 folds after 8 rounds against 48 with the markers fixed)
MARKER_SLACK = 0.0
#: largest move of a point in one round, in median edges of the remeshed surface
TRUST = 4.0
#: longest edge a move may make, in median edges of the remeshed surface
EDGE_CAP = 8.0
#: weight of the chord term: edge midpoints and triangle centres farther than CHORD_TOL (relative to the
#: target's diagonal) from the target surface are pulled towards it (a long edge across a concavity)
CHORD_WEIGHT = 10.0
CHORD_TOL = 0.01
#: weight of the area term against the shape term
LAMBDA = 1.0
#: with other target frames: rounds after the first phase (the map's frame alone), in every frame, and the
#: rings moved around the folds there
FRAME_ROUNDS = 6
FRAME_RINGS = 3
#: with other target frames: a triangle enters the energy of another frame where its ``det J`` there is
#: below this (folded, or close to it), its points carried there by the affine map of the target
#: triangle they lie on (exact at the points, linear around them)
FRAME_MARGIN = 0.25
#: the restart (:func:`untangle_restart`): rounds, rings moved around the folded and far-chord triangles,
#: and the chord weight.  The first run's last rounds stall once ε is small (the barrier holds the
#: inverted triangles' corners) and its edge cap keeps the corners of the hock's long triangles from
#: crossing; a second run from its best map, with ε started afresh and no edge cap (the chord term, ten
#: times stronger, keeps long edges near the surface instead), turns them back.  Horse -> elephant, from
#: the same map: folds at frame 0 6 -> 1, max distance 2.51 % -> 2.05 % (with RESTART_FAR; chord weight
#: 10 instead of 100: 2 folds, max 3.08 %; 1,000: no better than the start; 300 and tolerance 0.8 %: 4)
RESTART_ROUNDS = 20
RESTART_RINGS = 8
RESTART_CHORD_WEIGHT = 100.0
#: the restart also moves the triangles with a chord farther than this from the target (relative to the
#: target's diagonal; and RESTART_RINGS rings): long edges away from the folds.  Horse -> elephant: 1 fold
#: left at frame 0 against 2 without, max 2.05 % against 2.17 %, +60 % of the restart's time; at the chord
#: tolerance itself (1 %) it moved ~5,000 points a round and left 4 folds
RESTART_FAR = 0.018


def _plane_bases(N):
    """Two unit vectors spanning the plane ⟂ each row of ``N`` (unit; a zero row is taken as z)."""
    N = np.where((np.abs(N).sum(1) > 0)[:, None], N, np.array([[0.0, 0, 1]]))
    a = np.where(np.abs(N[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(N, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(N, t1)


def _reference(Vs, F, scale):
    """Per source triangle: the inverse of its 2×2 edge matrix in its own plane (scaled), and its area."""
    e1 = (Vs[F[:, 1]] - Vs[F[:, 0]]) * scale
    e2 = (Vs[F[:, 2]] - Vs[F[:, 0]]) * scale
    l1 = np.linalg.norm(e1, axis=1)
    c = np.linalg.norm(np.cross(e1, e2), axis=1)
    R = np.zeros((len(F), 2, 2))
    R[:, 0, 0] = l1
    R[:, 0, 1] = np.einsum("ij,ij->i", e1, e2) / l1
    R[:, 1, 1] = c / l1
    return np.linalg.inv(R), 0.5 * c


def _chi(D, eps):
    """(D + √(ε² + D²)) / 2, without cancellation for D < 0."""
    D = np.asarray(D, float)
    root = np.sqrt(eps * eps + D * D)
    return np.where(D >= 0, 0.5 * (D + root), 0.5 * eps * eps / np.maximum(root - D, 1e-300))


def surface_energy(P, F, T1, T2, Rinv, area, eps, lam=LAMBDA, grad=True):
    """The energy (module docstring) of points ``P`` with frozen face planes ``(T1, T2)``; and its gradient
    ``(n, 3)`` (in 3D, before the restriction to the tangent planes).  Also returns ``det J`` per face.

    Written out element by element (2×2 matrices, no batched BLAS: it is called thousands of times)."""
    d1 = P[F[:, 1]] - P[F[:, 0]]
    d2 = P[F[:, 2]] - P[F[:, 0]]
    a = (d1 * T1).sum(1)  # Dm = [[a, b], [c, d]]: columns are the two edges in the face plane
    c = (d1 * T2).sum(1)
    b = (d2 * T1).sum(1)
    d = (d2 * T2).sum(1)
    r00, r01, r10, r11 = Rinv[:, 0, 0], Rinv[:, 0, 1], Rinv[:, 1, 0], Rinv[:, 1, 1]
    j00, j01 = a * r00 + b * r10, a * r01 + b * r11
    j10, j11 = c * r00 + d * r10, c * r01 + d * r11
    det = j00 * j11 - j01 * j10
    root = np.sqrt(eps * eps + det * det)
    chi = np.maximum(_chi(det, eps), 1e-300)
    num = j00 * j00 + j01 * j01 + j10 * j10 + j11 * j11 + lam * (det * det + 1.0)
    f = num / chi
    E = float((area * f).sum())
    if not grad:
        return E, det
    dchi = 0.5 * (1.0 + det / root)
    w = area / chi
    cd = w * (2 * lam * det - f * dchi)  # times d det / dJ = cof(J)
    g00, g01 = 2 * w * j00 + cd * j11, 2 * w * j01 - cd * j10
    g10, g11 = 2 * w * j10 - cd * j01, 2 * w * j11 + cd * j00
    # dE/dDm = dE/dJ @ Rinv^T
    ga, gb = g00 * r00 + g01 * r01, g00 * r10 + g01 * r11
    gc, gd = g10 * r00 + g11 * r01, g10 * r10 + g11 * r11
    g1 = ga[:, None] * T1 + gc[:, None] * T2
    g2 = gb[:, None] * T1 + gd[:, None] * T2
    n = len(P)
    G = np.empty_like(P)
    for k in range(3):
        G[:, k] = (np.bincount(F[:, 1], g1[:, k], n) + np.bincount(F[:, 2], g2[:, k], n)
                   - np.bincount(F[:, 0], g1[:, k] + g2[:, k], n))
    return E, det, G


def _lbfgs(fun, x, iters, memory=8):
    """Minimize ``fun`` (returning value and gradient) from ``x``: L-BFGS with a backtracking (Armijo) line
    search; no BLAS.  Measured on the first global round of horse -> elephant (200 iterations, same
    process, load 13-16): this one 1.93 s CPU (226 evaluations), ``scipy.optimize``'s L-BFGS-B 2.08 s
    (250; final energy 0.2 % lower) at ``OMP_NUM_THREADS=1`` -- the same speed -- but 21.6 s CPU and
    123 s wall with the default BLAS threads (their spin-waiting on a loaded 2-core machine), against
    1.9 s / 15.5 s here.  So it is kept for not depending on the thread setting, not for speed."""
    E, g = fun(x)
    S, Y = [], []
    for _ in range(int(iters)):
        q = g.copy()
        al = []
        for s_, y_ in zip(reversed(S), reversed(Y)):
            rho = 1.0 / (y_ * s_).sum()
            a_ = rho * (s_ * q).sum()
            al.append((rho, a_))
            q -= a_ * y_
        if S:
            q *= (S[-1] * Y[-1]).sum() / (Y[-1] * Y[-1]).sum()
        else:
            q *= 1.0 / max(np.sqrt((g * g).sum()), 1e-300)
        for (s_, y_), (rho, a_) in zip(zip(S, Y), reversed(al)):
            q += (a_ - rho * (y_ * q).sum()) * s_
        p = -q
        slope = (g * p).sum()
        if not slope < 0:
            p, slope = -g, -(g * g).sum()
            S, Y = [], []
        t = 1.0
        for _ in range(30):
            E2, g2 = fun(x + t * p)
            if np.isfinite(E2) and E2 <= E + 1e-4 * t * slope:
                break
            t *= 0.5
        else:
            break
        s_, y_ = t * p, g2 - g
        if (s_ * y_).sum() > 1e-12 * np.sqrt((s_ * s_).sum() * (y_ * y_).sum()):
            S.append(s_)
            Y.append(y_)
            if len(S) > memory:
                S.pop(0)
                Y.pop(0)
        x, E, g = x + s_, E2, g2
        if abs(slope) * t < 1e-12 * max(abs(E), 1.0):
            break
    return x


def _interp_normals(Nv, Ft, face, bary):
    N = np.einsum("nk,nkd->nd", bary, Nv[Ft[face]])
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)


def untangle_surface(P, face, F, V_source, locator: SurfaceLocator, fixed=(), free=None, V_reference=None,
                     rounds: int = ROUNDS,
                     inner: int = INNER, lam: float = LAMBDA, global_rounds: int = GLOBAL_ROUNDS,
                     rings: int | None = RINGS, marker_slack: float = MARKER_SLACK, chord_weight: float = CHORD_WEIGHT, chord_tol: float = CHORD_TOL,
                     frames=None, frame_rounds: int = FRAME_ROUNDS, frame_rings: int = FRAME_RINGS,
                     frame_margin: float = FRAME_MARGIN, trust: float = TRUST, edge_cap: float = EDGE_CAP,
                     far_chords: bool = False, far_tol: float | None = None, log=None):
    """Untangle the surface ``(P, F)`` lying on ``locator``'s mesh, moving its points along that surface.

    Parameters
    ----------
    P : (n, 3) float64
        Points on the target surface, one per source vertex.
    face : (n,) int64
        The target triangle of each point.
    F : (m, 3) int64
        The source connectivity.
    V_source : (n, 3) float64
        The source vertices (the reference shapes of the triangles, scaled to the target's area).
    V_reference : (n, 3) float64, optional
        The registered source (in the target's units): where its triangles are well shaped (area within
        ×4 of the scaled source's, not slivers) they are the reference instead, so that a map without
        folds stays near the registration.
    locator : SurfaceLocator
    fixed : (k,) int
        The markers: they stay within ``marker_slack`` × the target's diagonal of their points.
    free : (n,) bool, optional
        Points allowed to move (default: all but ``fixed``).
    rounds, inner : int
        Outer rounds (reprojection) and L-BFGS iterations per round.
    lam : float
    chord_weight, chord_tol : float
        The chord term (:data:`CHORD_WEIGHT`, :data:`CHORD_TOL`; weight 0: none).
    trust, edge_cap : float
        The trust radius and the edge cap, in median edges (:data:`TRUST`, :data:`EDGE_CAP`).
    far_chords : bool
        After the global rounds, also move the triangles with a centre or an edge midpoint farther than
        ``far_tol`` (default ``chord_tol``; relative to the target's diagonal) from the target, and ``rings``
        rings around them, not only the folded ones: the chord term then shortens long edges away from the
        folds too.
    frames : (K, p, 3) float64, optional
        Other frames of the target (same connectivity as ``locator``'s mesh): after the ``rounds`` at the
        map's frame, ``frame_rounds`` more (from the best map so far, moving the folds of any frame and
        ``frame_rings`` rings) untangle the map, which carries its barycentric coordinates to every frame,
        in those frames too (see :data:`FRAME_MARGIN`); the fold counts, the halving and the best round
        then count the folds of every frame.

    Returns
    -------
    face, bary, P, history
        ``history``: per round, a dict of folds (``frame_folds``: of the other frames, summed), smallest
        ``det J``, ε, energy.
    """
    t0 = time.perf_counter()
    P = np.array(P, float)
    face = np.array(face, np.int64)
    F = np.asarray(F, np.int64)
    n = len(P)
    Vt, Ft = locator.V, locator.F
    Nt = face_normals(Vt, Ft)
    Nv = vertex_normals(Vt, Ft)
    scale = np.sqrt(np.linalg.norm(np.cross(Vt[Ft[:, 1]] - Vt[Ft[:, 0]], Vt[Ft[:, 2]] - Vt[Ft[:, 0]]), axis=1).sum()
                    / np.linalg.norm(np.cross(V_source[F[:, 1]] - V_source[F[:, 0]],
                                              V_source[F[:, 2]] - V_source[F[:, 0]]), axis=1).sum())
    Rinv, area = _reference(np.asarray(V_source, float), F, scale)
    if V_reference is not None:
        # the registered surface's own triangles where they are well shaped (the shape the map should
        # keep); the source's, scaled, where the registration crumpled them
        Rx, ax = _reference(np.asarray(V_reference, float), F, 1.0)
        el2 = (np.linalg.norm(V_reference[F[:, [1, 2, 0]]] - V_reference[F], axis=2) ** 2).sum(1)
        good = (ax > 0.25 * area) & (ax < 4.0 * area) & (4 * np.sqrt(3) * ax > 0.3 * el2)
        Rinv[good], area[good] = Rx[good], ax[good]
    area = area / area.sum()
    allowed = np.ones(n, bool) if free is None else np.array(free, bool)
    fixed = np.asarray(fixed, np.int64)
    slack = float(marker_slack) * float(np.linalg.norm(np.ptp(locator.V, axis=0)))
    if slack <= 0:
        allowed[fixed] = False
    is_marker = np.zeros(n, bool)
    is_marker[fixed] = True
    A = adjacency_matrix(F, n).tocsr().astype(float)
    edges = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    diag = float(np.linalg.norm(np.ptp(Vt, axis=0)))
    _, bary = point_triangle(P, *(Vt[Ft[face, i]] for i in range(3)))
    history = []

    def planes(face):
        nf = Nt[face][F].sum(1)
        nf /= np.maximum(np.linalg.norm(nf, axis=1, keepdims=True), 1e-300)
        return _plane_bases(nf)

    P_orig = P.copy()
    face, bary = _marker_faces(P, face, bary, F, fixed, locator, Nt)
    T1, T2 = planes(face)
    _, det = surface_energy(P, F, T1, T2, Rinv, area, 1.0, lam, grad=False)
    eps = _next_eps(det, 1.0, 0.0)
    others = None if frames is None or not len(frames) else _Frames(frames, Vt, Ft)

    def count(P, face, bary, multi=True):
        """Folds at the map's frame, and summed over the other frames (0 without them or ``multi``)."""
        f0 = int(folded_faces(P, F, Vt, Ft, face).sum())
        return f0, (0 if others is None or not multi else int(others.folded(face, bary, F).sum()))

    folds0, folds_k = count(P, face, bary, False)
    folds = folds0 + folds_k
    best = (folds0, face.copy(), bary.copy(), P.copy())
    det_next = None
    # two phases: `rounds` at the map's frame, then (with other frames) `frame_rounds` in every frame, from
    # the best map of the first
    end, phase2 = int(rounds), None
    r = -1
    while True:
        r += 1
        if phase2 is None and r >= end and others is not None and frame_rounds > 0:
            phase2, end = r, r + int(frame_rounds)
            _, face, bary, P = best
            T1, T2 = planes(face)
            _, det = surface_energy(P, F, T1, T2, Rinv, area, eps, lam, grad=False)
            folds0, folds_k = count(P, face, bary)
            folds = folds0 + folds_k
            best = (folds, face.copy(), bary.copy(), P.copy())
            det_next = others.dets(face, bary, F, Rinv, area, lam)
            if folds == 0 and min(det.min(), det_next.min()) > 0:
                break
            eps = max(eps, _next_eps(np.r_[det, det_next.min(0)], eps, 0.0))
        if r >= end:
            break
        multi = phase2 is not None
        bad = np.zeros(n, bool)
        bad[F[det <= 0].ravel()] = True
        if multi:  # the folds of the other frames too
            det_k = det_next if det_next is not None else others.dets(face, bary, F, Rinv, area, lam)
            bad[F[(det_k <= 0).any(0)].ravel()] = True
        if far_chords and chord_weight > 0 and not (r < global_rounds or rings is None):
            bad[F[_far_faces(P, edges, F, locator, (chord_tol if far_tol is None else far_tol) * diag)].ravel()] = True
        if r < global_rounds or rings is None:
            mov = allowed & ~is_marker
        else:  # the folded triangles (det J <= 0 in their planes) and `rings` rings around them
            mov = bad.copy()
            for _ in range(int(frame_rings if multi else rings)):
                mov |= (A @ mov.astype(float)) > 0
            mov &= allowed & ~is_marker
        mov |= allowed & is_marker & bad  # a marker moves (within its slack) only as a corner of a fold
        idx = np.where(mov)[0]
        if not len(idx):
            if phase2 is None:
                end = r  # on to the other frames (if any)
                r -= 1
                continue
            break
        fs = np.where(mov[F].any(1))[0]  # the faces whose energy changes
        Fs, T1s, T2s, Rs, As = F[fs], T1[fs], T2[fs], Rinv[fs], area[fs]
        N = _interp_normals(Nv, Ft, face, bary)
        B1, B2 = _plane_bases(N[idx])
        P0 = P.copy()
        k = len(idx)

        chords = _chords(P, edges, F, locator, chord_tol * diag, mov) if chord_weight > 0 else None
        # the (face, other frame) pairs near a fold there, their points carried there affinely
        # (a triangle folded at the map's frame is already in its energy there: not again)
        pairs = others.pairs(face, F, fs[det[fs] > 0], det_k[:, fs[det[fs] > 0]], frame_margin, Rinv, area) if multi else None

        def fun(u, eps=eps):
            Q = P0.copy()
            Q[idx] += u[:k, None] * B1 + u[k:, None] * B2
            E, _, G = surface_energy(Q, Fs, T1s, T2s, Rs, As, eps, lam)
            if chords is not None:
                E += _chord_term(Q, chords, chord_weight / diag ** 2, G)
            if pairs is not None:
                E += pairs.energy(Q, eps, lam, G)
            Gi = G[idx]
            return E, np.r_[(Gi * B1).sum(1), (Gi * B2).sum(1)]

        E0 = surface_energy(P0, Fs, T1s, T2s, Rs, As, eps, lam, grad=False)[0]
        step = _lbfgs(fun, np.zeros(2 * k), inner)
        # a trust radius: no point moves more than TRUST median edges in one round (its tangent plane is
        # only good nearby, and a long step reprojects onto another part of the target)
        el = np.linalg.norm(P[edges[:, 0]] - P[edges[:, 1]], axis=1)
        radius = trust * float(np.median(el))
        ln = np.hypot(step[:k], step[k:])
        shrink = np.minimum(1.0, radius / np.maximum(ln, 1e-300))
        step = step * np.r_[shrink, shrink]
        # back onto the target; halve the step while the reprojection adds folds
        for halved in range(5):
            Q = P0[idx] + step[:k, None] * B1 + step[k:, None] * B2
            f2, W2, pts, dq = locator.query(Q)
            # a point whose closest point is far from where it was sent left its part of the surface: it stays
            away = dq > 0.5 * radius
            # a point whose closest point faces against where it was: keep it on a triangle facing like that
            wrong = ((Nt[f2] * N[idx]).sum(1) <= 0.0) & ~away
            if wrong.any():
                w = np.where(wrong)[0]
                fw, Ww, pw, dw = locator.query(Q[w], normals=N[idx[w]], min_cos=0.0)
                # only nearby: the masked search widens until it finds a triangle, which can be far away
                ok = (fw >= 0) & (dw <= 2.0 * np.linalg.norm(Q[w] - P0[idx[w]], axis=1))
                f2[w[ok]], W2[w[ok]], pts[w[ok]] = fw[ok], Ww[ok], pw[ok]
                pts[w[~ok]], f2[w[~ok]], W2[w[~ok]] = P0[idx[w[~ok]]], face[idx[w[~ok]]], bary[idx[w[~ok]]]
            # a point whose new place stretches one of its edges beyond `edge_cap` median edges (and beyond
            # what it was) stays: such an edge bridges a concavity or spans a limb.  Until none does: a point
            # that stays can stretch the edge to a neighbour that moved
            while r >= global_rounds:
                Pt = P.copy()
                Pt[idx] = np.where(away[:, None], P0[idx], pts)
                e_new = np.linalg.norm(Pt[edges[:, 0]] - Pt[edges[:, 1]], axis=1)
                long = (e_new > edge_cap * np.median(el)) & (e_new > el * (1 + 1e-9))
                stretched = np.zeros(n, bool)
                stretched[edges[long].ravel()] = True
                add = stretched[idx] & ~away
                if not add.any():
                    break
                away |= add
            if slack > 0:  # a marker stays within `slack` of where it was asked to be
                mk = is_marker[idx]
                away[mk] |= np.linalg.norm(pts[mk] - P_orig[idx[mk]], axis=1) > slack
            if away.any():
                pts[away], f2[away], W2[away] = P0[idx[away]], face[idx[away]], bary[idx[away]]
            Pn, fn, bn = P.copy(), face.copy(), bary.copy()
            Pn[idx], fn[idx], bn[idx] = pts, f2, W2
            nf0, nfk = count(Pn, fn, bn, multi)
            # before the other frames join (the global rounds), only the map's own frame counts
            new_folds = nf0 + nfk if multi else nf0
            if new_folds <= (folds if multi else folds0) or halved == 4:
                break
            step = 0.5 * step
        P, face, bary, folds0, folds_k = Pn, fn, bn, nf0, nfk
        folds = folds0 + folds_k
        T1, T2 = planes(face)
        E1, det = surface_energy(P, F, T1, T2, Rinv, area, eps, lam, grad=False)
        E1s = surface_energy(P, Fs, T1[fs], T2[fs], Rs, As, eps, lam, grad=False)[0]
        if pairs is not None:
            E1s += pairs.energy(P, eps, lam)
        history.append({"round": r, "moved": int(k), "folds": folds0, "frame_folds": folds_k if multi else None,
                        "pairs": 0 if pairs is None else int(len(pairs.faces)), "min_det": float(det.min()),
                        "eps": float(eps), "energy": E1, "halved": halved, "seconds": round(time.perf_counter() - t0, 2)})
        if log:
            log(history[-1])
        score = folds if multi else folds0
        if score < best[0] or (score == best[0] and score == 0):
            best = (score, face.copy(), bary.copy(), P.copy())
        sigma = max(1.0 - E1s / max(E0 + (pairs.energy(P0, eps, lam) if pairs is not None else 0.0), 1e-300), 0.1)
        det_next = others.dets(face, bary, F, Rinv, area, lam) if multi else None
        dmin = det if det_next is None else np.r_[det, det_next.min(0)]
        e_new = _next_eps(dmin, eps, sigma)
        eps = max(e_new, EPS_DECAY * eps) if score else e_new
        if score == 0 and dmin.min() > 0 and (r >= global_rounds or abs(E0 - E1s) < 1e-4 * E1s):
            if phase2 is None:
                end = r + 1  # on to the other frames (if any)
                continue
            break
    _, face, bary, P = best
    # markers first, by a hair (they stay within 1e-6 of a target edge of their vertex): an interior point
    # has one closest triangle
    mk = np.zeros(n, bool)
    mk[fixed] = True
    face, bary, P = _unambiguous(P, face, bary, locator, Nt, np.where(mk)[0], steps=(1e-6, 1e-4))
    face, bary, P = _unambiguous(P, face, bary, locator, Nt, np.where(~mk)[0])
    return face, bary, P, history


def untangle_restart(P, face, F, V_source, locator: SurfaceLocator, fixed=(), V_reference=None,
                     rounds: int = RESTART_ROUNDS, rings: int = RESTART_RINGS,
                     chord_weight: float = RESTART_CHORD_WEIGHT, **kw):
    """A second :func:`untangle_surface` from a map it returned: ε started afresh, every round moving the
    folded triangles and ``rings`` rings around them, no edge cap, a stronger chord term
    (:data:`RESTART_ROUNDS`), and the triangles with a chord farther than :data:`RESTART_FAR` from the
    target.  It keeps the round with the fewest folds, never more than it was given.  Other keywords go to
    :func:`untangle_surface` (``frames`` then untangles in the other frames after these rounds)."""
    kw.setdefault("edge_cap", np.inf)
    kw.setdefault("far_chords", True)
    kw.setdefault("far_tol", RESTART_FAR)
    return untangle_surface(P, face, F, V_source, locator, fixed=fixed, V_reference=V_reference, rounds=rounds,
                            global_rounds=0, rings=rings, chord_weight=chord_weight, **kw)


def _marker_faces(P, face, bary, F, fixed, locator, Nt):
    """A marker sits on a target vertex, which every triangle around it contains: give it the one facing
    most like the target triangles under its remeshed neighbours (the closest-point query picks any, and on
    a thin part's rim -- an ear flap -- one facing the other way makes the marker's remeshed triangles fold
    by the fold test, though nothing is folded)."""
    fixed = np.unique(np.asarray(fixed, np.int64))
    if not len(fixed):
        return face, bary
    face, bary = face.copy(), bary.copy()
    Vt, Ft = locator.V, locator.F
    d, vt = locator.tree.query(P[fixed])
    on = d <= 1e-12 * max(float(np.linalg.norm(np.ptp(Vt, axis=0))), 1e-300)
    # per marker, the target normals under its neighbours in the remeshed surface
    inc = F[np.isin(F, fixed).any(1)]
    for v, t in zip(fixed[on], vt[on]):
        nb = np.unique(inc[(inc == v).any(1)])
        nb = nb[nb != v]
        if not len(nb):
            continue
        ref = Nt[face[nb]].sum(0)
        cand = locator.vf[t].indices
        best = cand[int(np.argmax(Nt[cand] @ ref))]
        if best != face[v]:
            face[v] = best
            bary[v] = (Ft[best] == t).astype(float)
    return face, bary


class _Frames:
    """Other frames of the target (same connectivity): the map's points carried there by their barycentric
    coordinates, their folds, ``det J`` in those frames' planes, and the pairs of a triangle and a frame
    that join the energy."""

    def __init__(self, frames, Vt0, Ft):
        self.V = np.asarray(frames, float)
        self.Ft = Ft
        self.V0 = Vt0
        self.N = np.stack([face_normals(V, Ft) for V in self.V])

    def positions(self, face, bary):
        return np.einsum("nk,tnkd->tnd", bary, self.V[:, self.Ft[face]])

    def folded(self, face, bary, F):
        """(K, m) bool: the fold test of every other frame (its own target normals)."""
        Pk = self.positions(face, bary)
        d1 = np.take(Pk, F[:, 1], axis=1) - np.take(Pk, F[:, 0], axis=1)
        d2 = np.take(Pk, F[:, 2], axis=1) - np.take(Pk, F[:, 0], axis=1)
        nt = self.N[:, face][:, F].sum(2)
        return np.einsum("tij,tij->ti", np.cross(d1, d2), nt) <= 0

    def dets(self, face, bary, F, Rinv, area, lam):
        """(K, m): ``det J`` of every triangle in every other frame, in that frame's fold-test planes."""
        Pk = self.positions(face, bary)
        out = np.empty((len(self.V), len(F)))
        for t in range(len(self.V)):
            nf = self.N[t][face][F].sum(1)
            nf /= np.maximum(np.linalg.norm(nf, axis=1, keepdims=True), 1e-300)
            T1, T2 = _plane_bases(nf)
            out[t] = surface_energy(Pk[t], F, T1, T2, Rinv, area, 1.0, lam, grad=False)[1]
        return out

    def pairs(self, face, F, fs, det_fs, margin, Rinv, area):
        """The pairs (triangle of ``fs``, other frame) with ``det J`` below ``margin`` there."""
        kk, jj = np.nonzero(det_fs < margin)
        if not len(kk):
            return None
        return _FramePairs(self, face, F, fs[jj], kk, Rinv, area)


class _FramePairs:
    """Energy terms of triangles in other frames: each corner point ``q`` (on the map's frame) is carried
    to frame ``k`` by the affine map of the target triangle it lies on, ``A q + b`` (edges and a normal
    scaled by the square root of twice the area to the same edges and normal at frame ``k``)."""

    def __init__(self, fr, face, F, faces, frames, Rinv, area):
        self.faces, self.frames = faces, frames
        self.cv = F[faces].ravel()  # corner vertices
        kc = np.repeat(frames, 3)
        tri = fr.Ft[face[self.cv]]

        def frame_of(V):
            a, b, c = V[..., 0, :], V[..., 1, :], V[..., 2, :]
            e1, e2 = b - a, c - a
            nr = np.cross(e1, e2)
            ln = np.linalg.norm(nr, axis=-1, keepdims=True)
            return a, np.stack([e1, e2, nr / np.sqrt(np.maximum(ln, 1e-300))], axis=-1), ln[..., 0]

        a0, M0, l0 = frame_of(fr.V0[tri])
        ak, Mk, _ = frame_of(fr.V[kc[:, None], tri])
        ok = l0 > 1e-12 * max(float(np.median(l0)), 1e-300)  # degenerate target triangles carry by translation
        A = np.broadcast_to(np.eye(3), M0.shape).copy()
        A[ok] = Mk[ok] @ np.linalg.inv(M0[ok])
        self.A = A
        self.b = ak - np.einsum("cij,cj->ci", A, a0)
        nt = fr.N[kc, face[self.cv]].reshape(-1, 3, 3).sum(1)
        nt /= np.maximum(np.linalg.norm(nt, axis=1, keepdims=True), 1e-300)
        self.T1, self.T2 = _plane_bases(nt)
        self.R, self.area = Rinv[faces], area[faces]
        self.Fv = np.arange(3 * len(faces)).reshape(-1, 3)

    def energy(self, Q, eps, lam, G=None):
        """The pairs' energy at points ``Q`` (the map's frame); adds its gradient to ``G`` when given."""
        X = np.einsum("cij,cj->ci", self.A, Q[self.cv]) + self.b
        if G is None:
            return surface_energy(X, self.Fv, self.T1, self.T2, self.R, self.area, eps, lam, grad=False)[0]
        E, _, Gx = surface_energy(X, self.Fv, self.T1, self.T2, self.R, self.area, eps, lam)
        Gq = np.einsum("cji,cj->ci", self.A, Gx)
        for c in range(3):
            G[:, c] += np.bincount(self.cv, Gq[:, c], len(G))
        return E


def _unambiguous(P, face, bary, locator, Nt, ids=None, steps=(0.02, 0.05, 0.1, 0.2, 0.4)):
    """Move points that lie where the target touches or crosses itself (another triangle, facing the other
    way, is as close) a little into their own triangle, so that any closest-point query names a triangle
    facing like theirs (the fold test of a remeshed frame uses the closest target triangle)."""
    ids = np.arange(len(P)) if ids is None else np.asarray(ids, np.int64)
    f2, _, _, _ = locator.query(P[ids])
    amb = ids[(f2 != face[ids]) & ((Nt[f2] * Nt[face[ids]]).sum(1) <= 0)]
    Vt, Ft = locator.V, locator.F
    for t in steps:
        if not len(amb):
            break
        W = (1 - t) * bary[amb] + t / 3.0
        Q = np.einsum("nk,nkd->nd", W, Vt[Ft[face[amb]]])
        g, _, _, _ = locator.query(Q)
        ok = (g == face[amb]) | ((Nt[g] * Nt[face[amb]]).sum(1) > 0)
        P[amb[ok]], bary[amb[ok]] = Q[ok], W[ok]
        amb = amb[~ok]
    return face, bary, P


def _far_faces(P, edges, F, locator, tol):
    """Boolean per triangle of ``(P, F)``: its centre or one of its edge midpoints is farther than ``tol``
    from the target surface."""
    far = locator.query(P[F].mean(1))[3] > tol
    e_far = locator.query(0.5 * (P[edges[:, 0]] + P[edges[:, 1]]))[3] > tol
    n = len(P)
    key = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    ek = edges[:, 0] * n + edges[:, 1]
    hit = np.isin(key[:, 0] * n + key[:, 1], ek[e_far]).reshape(3, -1).any(0)
    return far | hit


def _chords(P, edges, F, locator, tol, mov):
    """The edge midpoints and triangle centres of ``(P, F)`` farther than ``tol`` from the target surface
    (with a moving vertex): per such point its vertices, their weights, the closest surface point and the
    unit direction away from it (the linearized distance of the chord term)."""
    groups = []
    for ids, w in ((edges, 0.5), (F, 1.0 / 3.0)):
        ids = ids[mov[ids].any(1)]
        X = P[ids].mean(1)
        _, _, cp, d = locator.query(X)
        far = d > tol
        if far.any():
            u = (X[far] - cp[far]) / d[far, None]
            groups.append((ids[far], w, cp[far], u, tol))
    return groups or None


def _chord_term(Q, chords, weight, G):
    """Σ weight · max(0, (x̄ − c)·u − tol)² over the far chord points; adds its gradient to ``G``."""
    E = 0.0
    n = len(Q)
    for ids, w, cp, u, tol in chords:
        X = Q[ids].mean(1)
        d = ((X - cp) * u).sum(1) - tol
        d = np.maximum(d, 0.0)
        E += weight * float((d * d).sum())
        g = (2 * weight * w) * d[:, None] * u
        for j in range(ids.shape[1]):
            for c in range(3):
                G[:, c] += np.bincount(ids[:, j], g[:, c], n)
    return E


def _next_eps(det, eps, sigma):
    mindet = float(det.min())
    mu = (1.0 - sigma) * _chi(mindet, eps)
    if mindet < mu:
        return 2.0 * np.sqrt(mu * (mu - mindet))
    return 1e-10
