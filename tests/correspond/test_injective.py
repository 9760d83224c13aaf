"""Global untangling on the target surface (``meshseq.correspond.injective``) against independent counts.

A coarse icosphere is mapped onto a finer one (other connectivity) with a *mirrored* cap: the points of
the vertices above z = 0.45 are reflected through the plane x = 0.  They stay on the sphere, but the cap
is turned inside out, which tangential smoothing (``untangle``) cannot undo: an average of mirrored
neighbours is still mirrored.  On a unit sphere the outward normal at a point is the point itself, so a
remeshed triangle is folded when its normal points against its centroid: a count that shares nothing
with the code under test.  Distances to the target surface come from libigl.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.correspond import injective
from meshseq.correspond.injective import surface_energy, untangle_surface
from meshseq.correspond.untangle import untangle
from meshhelpers import icosphere, mirrored_cap

igl = pytest.importorskip("igl")


def _sphere_folds(P, F):
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    return int(np.sum(np.einsum("ij,ij->i", n, P[F].mean(1)) <= 0))


def _mirrored():
    return mirrored_cap(5)


def test_a_mirrored_cap_is_turned_back():
    V, F, Vt, Ft, loc, face, pts, fixed, cap = _mirrored()
    before = _sphere_folds(pts, F)
    assert before >= 50
    # what the tangential smoothing leaves (the reason for this module)
    _, _, Ps, _ = untangle(pts, face, F, loc, fixed=fixed, rounds=20)
    assert _sphere_folds(Ps, F) >= 10
    f2, W, P2, history = untangle_surface(pts, face, F, V, loc, fixed=fixed)
    assert _sphere_folds(P2, F) == 0
    assert history[-1]["folds"] == 0 and history[0]["folds"] < before
    # on the target, in the triangle the map names, with those barycentric coordinates; markers stay
    assert np.sqrt(igl.point_mesh_squared_distance(P2, Vt, Ft)[0]).max() < 1e-12
    assert np.allclose(np.einsum("nk,nkd->nd", W, Vt[Ft[f2]]), P2, atol=1e-12)
    assert np.all(W >= -1e-12) and np.allclose(W.sum(1), 1)
    # markers stay (the default), or slide at most marker_slack x the target's diagonal
    assert np.array_equal(P2[fixed], pts[fixed])
    diag = float(np.linalg.norm(np.ptp(Vt, axis=0)))
    _, _, P3, _ = untangle_surface(pts, face, F, V, loc, fixed=fixed, marker_slack=1e-3)
    assert np.linalg.norm(P3[fixed] - pts[fixed], axis=1).max() <= 1e-3 * diag * (1 + 1e-9)
    assert _sphere_folds(P3, F) == 0
    # the map is close to the identity again (the sphere onto itself): the cap went back, not elsewhere
    assert np.linalg.norm(P2 - V / np.linalg.norm(V, axis=1, keepdims=True), axis=1).max() < 0.25


def test_energy_gradient_against_central_differences():
    rng = np.random.default_rng(3)
    V, F = icosphere(1)
    P = V + 0.2 * rng.standard_normal(V.shape)
    N = rng.standard_normal((len(F), 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    T1, T2 = injective._plane_bases(N)
    assert np.allclose((T1 * N).sum(1), 0) and np.allclose((T2 * N).sum(1), 0) and np.allclose((T1 * T2).sum(1), 0)
    Rinv, area = injective._reference(V, F, 1.7)
    for eps in (1.0, 1e-2):
        E, det, G = surface_energy(P, F, T1, T2, Rinv, area, eps)
        assert (det < 0).any()  # some triangles are folded: the barrier's branch is exercised
        num = np.zeros_like(P)
        h = 1e-6
        for i in range(len(P)):
            for c in range(3):
                d = np.zeros_like(P)
                d[i, c] = h
                num[i, c] = (surface_energy(P + d, F, T1, T2, Rinv, area, eps, grad=False)[0]
                             - surface_energy(P - d, F, T1, T2, Rinv, area, eps, grad=False)[0]) / (2 * h)
        assert np.abs(num - G).max() < 1e-6 * np.abs(G).max()


def test_energy_matches_the_formula_on_one_triangle():
    # a right triangle onto itself scaled by 2 in x, in the plane z = 0: J = diag(2, 1)
    Vs = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    F = np.array([[0, 1, 2]])
    P = Vs * [2, 1, 1]
    Rinv, area = injective._reference(Vs, F, 1.0)
    T1, T2 = np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])
    eps, lam = 0.3, 0.7
    det = 2.0
    chi = 0.5 * (det + np.sqrt(eps ** 2 + det ** 2))
    E, d = surface_energy(P, F, T1, T2, Rinv, area, eps, lam, grad=False)
    assert d[0] == pytest.approx(det)
    assert E == pytest.approx(0.5 * (4 + 1 + lam * (det ** 2 + 1)) / chi)
    # mirrored (x -> -x): det -2, and chi is the small positive (D + sqrt(eps^2 + D^2)) / 2
    E2, d2 = surface_energy(P * [-1, 1, 1], F, T1, T2, Rinv, area, eps, lam, grad=False)
    chi2 = 0.5 * (-2 + np.sqrt(eps ** 2 + 4))
    assert d2[0] == pytest.approx(-2) and E2 == pytest.approx(0.5 * (5 + lam * 5) / chi2, rel=1e-9)


def test_the_result_is_the_best_round_and_never_worse():
    V, F, Vt, Ft, loc, face, pts, fixed, _ = _mirrored()
    before = _sphere_folds(pts, F)
    _, _, P2, history = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=1, inner=5)
    assert _sphere_folds(P2, F) <= min(before, min(h["folds"] for h in history))
    _, _, P0, h0 = untangle_surface(pts, face, F, V, loc, fixed=fixed, rounds=0)
    assert np.array_equal(P0, pts) and h0 == []
