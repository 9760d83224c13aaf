"""The guards of the surface untangling (``meshseq.correspond.injective``), each on a small case where it binds.

- the trust radius: no point moves farther than ``trust`` median edges in one round;
- the edge cap: after the global rounds, no edge grows beyond ``edge_cap`` median edges (or beyond what
  it was);
- the chord term: edges bridging a valley of the target are pulled down into it;
- the other frames: a map that folds in another frame of the target is untangled there too.

Distances come from libigl, folds from the geometry of the case (a plane's normal, a sphere's centroid),
not from the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.correspond import injective
from meshseq.correspond.closest import SurfaceLocator
from meshseq.correspond.injective import untangle_surface
from meshhelpers import grid, icosphere, mirrored_cap

igl = pytest.importorskip("igl")


def _edges(F):
    return np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)


@pytest.fixture(scope="module")
def mirrored():
    """A coarse icosphere on a finer one with its cap mirrored through x = 0 (turned inside out)."""
    V, F, _, _, loc, face, pts, fixed, _ = mirrored_cap(4)
    E = _edges(F)
    med = float(np.median(np.linalg.norm(pts[E[:, 0]] - pts[E[:, 1]], axis=1)))
    return V, F, loc, face, pts, fixed, E, med


def test_trust_radius_bounds_the_move_of_a_round(mirrored):
    V, F, loc, face, pts, fixed, _, med = mirrored
    _, _, P2, _ = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, trust=2.0)
    assert np.linalg.norm(P2 - pts, axis=1).max() <= 2.0 * med * (1 + 1e-9)
    # without it the cap's points go farther in that round (the guard binds here)
    _, _, P3, _ = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, trust=1e9)
    assert np.linalg.norm(P3 - pts, axis=1).max() > 3.0 * med


def test_edge_cap_holds_after_the_global_rounds(mirrored):
    V, F, loc, face, pts, fixed, E, med = mirrored
    el0 = np.linalg.norm(pts[E[:, 0]] - pts[E[:, 1]], axis=1)

    def too_long(P, cap):
        el = np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)
        return int(np.sum(el > np.maximum(cap * med, el0) * (1 + 1e-9)))

    # global_rounds=0: the cap applies from the first round
    _, _, P2, _ = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, global_rounds=0, edge_cap=1.2)
    assert too_long(P2, 1.2) == 0
    _, _, P3, _ = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, global_rounds=0, edge_cap=1e9)
    assert too_long(P3, 1.2) > 20  # the guard binds here


def _valley(nx, ny):
    """A unit square with a narrow valley along x = 0 (depth 0.15, width ~0.08)."""
    V, F = grid(nx, ny, size=(1.0, 1.0))
    V = V - [0.5, 0.5, 0]
    V[:, 2] = -0.15 * np.exp(-(V[:, 0] / 0.04) ** 2)
    return V, F


def _grid_over_valley():
    """A flat 11 x 6 grid laid over the valley, its points on the valley's surface, its corners fixed."""
    Vt, Ft = _valley(61, 21)
    Vs, Fs = grid(11, 6, size=(1.0, 1.0))
    Vs = Vs - [0.5, 0.5, 0]
    loc = SurfaceLocator(Vt, Ft)
    face, _, pts, _ = loc.query(Vs)
    diag = float(np.linalg.norm(np.ptp(Vt, axis=0)))
    fixed = np.array([0, 10, len(Vs) - 1, len(Vs) - 11])  # the corners
    return Vt, Ft, Vs, Fs, loc, face, pts, _edges(Fs), diag, fixed


def test_chord_term_pulls_bridging_edges_into_a_valley():
    Vt, Ft, Vs, Fs, loc, face, pts, E, diag, fixed = _grid_over_valley()

    def chord(P):  # edge midpoints and triangle centres to the valley surface
        Q = np.concatenate([0.5 * (P[E[:, 0]] + P[E[:, 1]]), P[Fs].mean(1)])
        return float(np.sqrt(igl.point_mesh_squared_distance(Q, Vt, Ft)[0]).max()) / diag

    before = chord(pts)
    assert before > 0.03  # the grid's edges bridge the valley
    _, _, P1, h1 = untangle_surface(pts, face, Fs, Vs, loc, fixed=fixed)
    _, _, P0, _ = untangle_surface(pts, face, Fs, Vs, loc, fixed=fixed, chord_weight=0.0)
    assert chord(P1) < 0.6 * before
    assert chord(P0) > 0.9 * before  # the shape term alone leaves them
    # on the surface, unfolded (the valley's normals all have n_z > 0.3: a fold faces down)
    assert np.sqrt(igl.point_mesh_squared_distance(P1, Vt, Ft)[0]).max() < 1e-12
    n = np.cross(P1[Fs[:, 1]] - P1[Fs[:, 0]], P1[Fs[:, 2]] - P1[Fs[:, 0]])
    assert np.all(n[:, 2] > 0) and h1[-1]["folds"] == 0


def test_chord_term_against_the_formula_and_its_gradient():
    rng = np.random.default_rng(5)
    Q = rng.standard_normal((6, 3))
    ids = np.array([[0, 1], [2, 3], [4, 5]])
    cp = rng.standard_normal((3, 3))
    u = rng.standard_normal((3, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    tol = 0.1
    chords = [(ids, 0.5, cp, u, tol)]
    G = np.zeros_like(Q)
    E = injective._chord_term(Q, chords, 3.0, G)
    d = ((0.5 * (Q[ids[:, 0]] + Q[ids[:, 1]]) - cp) * u).sum(1)  # (x̄ − c)·u
    assert (d > tol).any() and (d < tol).any()  # both branches of the max
    assert E == pytest.approx(3.0 * float((np.maximum(d - tol, 0.0) ** 2).sum()))
    h = 1e-6
    num = np.zeros_like(Q)
    for i in range(len(Q)):
        for c in range(3):
            e = np.zeros_like(Q)
            e[i, c] = h
            num[i, c] = (injective._chord_term(Q + e, chords, 3.0, np.zeros_like(Q))
                         - injective._chord_term(Q - e, chords, 3.0, np.zeros_like(Q))) / (2 * h)
    assert np.abs(num - G).max() < 1e-6 * max(np.abs(G).max(), 1.0)


def test_other_frames_are_untangled_too():
    """A square folded at frame 1 along the line x = 0.03 by 150° (a hinge: a knee, a hock).  A coarse map
    made at frame 0 alone has triangles straddling the hinge, which fold at frame 1; with ``frames`` the
    map is untangled there too, and stays unfolded at frame 0."""
    h0, a = 0.03, np.radians(150.0)
    Vt, Ft = grid(41, 41, size=(1.0, 1.0))
    Vt = Vt - [0.5, 0.5, 0]
    Vt[:, 0] = np.where(np.abs(Vt[:, 0] - h0) < 0.0126, h0, Vt[:, 0])  # a column of target vertices on the hinge
    bent = Vt.copy()
    x = Vt[:, 0] - h0
    right = x > 0
    bent[right, 0] = h0 + x[right] * np.cos(a)
    bent[right, 2] = x[right] * np.sin(a)
    n_right = np.array([-np.sin(a), 0.0, np.cos(a)])
    Vs, Fs = grid(9, 9, size=(1.0, 1.0))
    Vs = Vs - [0.5, 0.5, 0]
    loc = SurfaceLocator(Vt, Ft)
    face, _, pts, _ = loc.query(Vs)
    fixed = np.array([0, 8, 72, 80])

    def folds(P0, bary, face, frame1):
        """Remeshed triangles facing against the sum of the two halves' normals under their vertices."""
        P = np.einsum("nk,nkd->nd", bary, (bent if frame1 else Vt)[Ft[face]])
        n = np.cross(P[Fs[:, 1]] - P[Fs[:, 0]], P[Fs[:, 2]] - P[Fs[:, 0]])
        nv = np.where((P0[:, 0] > h0 + 1e-12)[:, None] & frame1, n_right, [0.0, 0.0, 1.0])
        return int(np.sum(np.einsum("ij,ij->i", n, nv[Fs].sum(1)) <= 0))

    f1, b1, P1, _ = untangle_surface(pts, face, Fs, Vs, loc, fixed=fixed)
    assert folds(P1, b1, f1, False) == 0 and folds(P1, b1, f1, True) >= 3  # made at frame 0 alone
    f2, b2, P2, h = untangle_surface(pts, face, Fs, Vs, loc, fixed=fixed, frames=bent[None])
    assert folds(P2, b2, f2, True) == 0 and folds(P2, b2, f2, False) == 0
    assert h[-1]["frame_folds"] == 0
    assert np.sqrt(igl.point_mesh_squared_distance(P2, Vt, Ft)[0]).max() < 1e-12
    assert np.array_equal(P2[fixed], pts[fixed])


def test_a_marker_on_a_rim_takes_the_triangle_facing_like_its_neighbours():
    """A marker sits on a target vertex, which triangles facing several ways share (a thin slab's corner:
    top and sides).  Given a side triangle (as a closest-point query may pick), the map gives it the top
    one, which its remeshed neighbours lie on, and keeps it on its vertex (within 1e-6 of an edge)."""
    from meshseq.geometry import box_mesh, face_normals

    Vt, Ft = box_mesh([-1, -1, 0], [1, 1, 0.05])
    Vs, Fs = grid(5, 5, size=(2.0, 2.0))
    Vs = Vs - [1.0, 1.0, -0.05]
    marker = 0  # the corner (-1, -1, 0.05), a vertex of the slab
    P = Vs.copy()
    P[1:, :2] *= 0.9  # the others inside the top face
    loc = SurfaceLocator(Vt, Ft)
    face, _, pts, _ = loc.query(P)
    corner = int(np.argmin(np.linalg.norm(Vt - Vs[marker], axis=1)))
    N = face_normals(Vt, Ft)
    around = np.where((Ft == corner).any(1))[0]
    face[marker] = around[np.argmax(N[around] @ [1.0, 0, 0] * -1)]  # the -x side triangle at the corner
    assert N[face[marker], 2] < 0.5
    f2, b2, P2, _ = untangle_surface(pts, face, Fs, Vs, loc, fixed=[marker], rounds=0)
    assert N[f2[marker], 2] > 0.99  # the top
    assert np.linalg.norm(P2[marker] - Vt[corner]) < 1e-6 * 2.0
    assert np.allclose(np.einsum("k,kd->d", b2[marker], Vt[Ft[f2[marker]]]), P2[marker], atol=1e-12)


def test_restart_turns_back_what_the_edge_cap_held(mirrored):
    """The restart (``untangle_restart``): a first run whose edge cap holds the mirrored cap's points (every
    fold stays) is untangled by a second one without the cap; the same restart with the cap kept leaves them."""
    V, F, loc, face, pts, fixed, _, _ = mirrored
    f1, _, P1, h1 = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, global_rounds=0, edge_cap=1.2,
                                     inner=30)
    centre = V.mean(0)

    def folds(P):  # against the sphere's outward normal
        n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
        return int(np.sum(np.einsum("ij,ij->i", n, P[F].mean(1) - centre) <= 0))

    assert folds(P1) > 100  # the cap held them
    _, _, P2, h2 = injective.untangle_restart(P1, f1, F, V, loc, fixed=fixed, rounds=4, inner=30)
    assert folds(P2) == 0 and h2[-1]["folds"] == 0
    assert np.sqrt(igl.point_mesh_squared_distance(P2, *_sphere(loc))[0]).max() < 1e-12  # on the target
    _, _, P3, _ = injective.untangle_restart(P1, f1, F, V, loc, fixed=fixed, rounds=1, inner=30, edge_cap=1.2)
    assert folds(P3) > 100


def _sphere(loc):
    return loc.V, loc.F


def test_far_chords_moves_long_edges_away_from_folds():
    """With ``far_chords`` the rounds after the global ones also move the triangles whose chords are far from
    the target, where there is no fold: the grid's edges across the valley come down into it; without it
    nothing moves (no fold, no global round)."""
    Vt, Ft, Vs, Fs, loc, face, pts, E, diag, fixed = _grid_over_valley()

    def chord(P):
        Q = np.concatenate([0.5 * (P[E[:, 0]] + P[E[:, 1]]), P[Fs].mean(1)])
        return float(np.sqrt(igl.point_mesh_squared_distance(Q, Vt, Ft)[0]).max()) / diag

    before = chord(pts)
    kw = dict(fixed=fixed, rounds=3, global_rounds=0, rings=1)
    _, _, P1, _ = untangle_surface(pts, face, Fs, Vs, loc, far_chords=True, **kw)
    _, _, P0, _ = untangle_surface(pts, face, Fs, Vs, loc, **kw)
    assert chord(P1) < 0.7 * before
    assert np.abs(P0 - pts).max() < 1e-9 * diag
    n = np.cross(P1[Fs[:, 1]] - P1[Fs[:, 0]], P1[Fs[:, 2]] - P1[Fs[:, 0]])
    assert np.all(n[:, 2] > 0)
