"""Fold repair (``meshseq.correspond.untangle``) against independent counts.

A coarse icosphere lies on a finer one (other connectivity); vertices pushed through their neighbours
make pleats.  On a unit sphere the outward normal at a point is the point itself, so a remeshed
triangle is folded when its normal points against its centroid: a count that shares nothing with the
code under test.  Distances to the target surface come from libigl.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshseq import save
from meshseq.cli.app import main
from meshseq.sequence import MeshSequence

from meshseq.correspond.closest import SurfaceLocator
from meshseq.correspond.untangle import untangle
from meshhelpers import icosphere

igl = pytest.importorskip("igl")


def _sphere_folds(P, F):
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    return int(np.sum(np.einsum("ij,ij->i", n, P[F].mean(1)) <= 0))


def _pleated():
    V, F = icosphere(3)
    Vt, Ft = icosphere(5)
    P = V.copy()
    north, south = int(np.argmax(V[:, 2])), int(np.argmin(V[:, 2]))
    a = int(next(v for v in F[(F == north).any(1)].ravel() if v != north))
    P[north] = P[a] + 1.6 * (P[a] - P[north])
    others = [v for v in np.unique(F[(F == south).any(1)]) if v != south]
    P[others[:2]] = P[south] + 1.8 * (P[south] - P[others[:2]])
    loc = SurfaceLocator(Vt, Ft)
    face, _, pts, _ = loc.query(P)
    return V, F, Vt, Ft, loc, face, pts


def test_pleats_are_smoothed_out_on_the_target():
    V, F, Vt, Ft, loc, face, pts = _pleated()
    before = _sphere_folds(pts, F)
    assert before >= 4
    # a marker two rings from the pushed pole (inside the smoothed region) and one far away
    north = int(np.argmax(V[:, 2]))
    ring1 = np.unique(F[(F == north).any(1)])
    ring2 = np.setdiff1d(np.unique(F[np.isin(F, ring1).any(1)]), ring1)
    fixed = np.array([int(ring2[0]), int(np.argmin(V[:, 1]))])
    f2, W, P2, history = untangle(pts, face, F, loc, fixed=fixed)
    assert _sphere_folds(P2, F) == 0
    assert history[0] == before and min(history) == 0
    # every point lies on the target, in the triangle the map names, with those barycentric coordinates
    d2 = igl.point_mesh_squared_distance(P2, Vt, Ft)[0]
    assert np.sqrt(d2).max() < 1e-12
    assert np.allclose(np.einsum("nk,nkd->nd", W, Vt[Ft[f2]]), P2, atol=1e-12)
    assert np.all(W >= -1e-12) and np.allclose(W.sum(1), 1)
    assert np.array_equal(P2[fixed], pts[fixed])  # markers stay
    # only vertices near the pleats move: most of the sphere keeps its place
    moved = np.linalg.norm(P2 - pts, axis=1) > 1e-12
    assert moved.sum() < 0.25 * len(V)


def test_no_rounds_or_no_folds_leave_the_surface_alone():
    V, F, Vt, Ft, loc, face, pts = _pleated()
    _, _, P0, h0 = untangle(pts, face, F, loc, rounds=0)
    assert np.array_equal(P0, pts) and h0 == [_sphere_folds(pts, F)]
    f, _, Q, _ = loc.query(V)  # an unfolded map: nothing to repair
    _, _, P1, h1 = untangle(Q, f, F, loc)
    assert h1 == [0] and np.array_equal(P1, Q)


class _WorseLater(SurfaceLocator):
    """Closest points, but from the second query on the moved points are scrambled first: a round that
    makes things worse."""

    calls = 0

    def query(self, P, *a, **k):
        self.calls += 1
        if self.calls > 1:
            P = P + 0.3 * np.random.default_rng(self.calls).standard_normal(P.shape)
        return super().query(P, *a, **k)


def test_the_repair_never_adds_folds():
    V, F, Vt, Ft, _, _, _ = _pleated()
    loc = _WorseLater(Vt, Ft)
    face, _, P, _ = loc.query(V + 0.1 * np.random.default_rng(0).standard_normal(V.shape))  # the first call
    before = _sphere_folds(P, F)
    _, _, P2, history = untangle(P, face, F, loc, rounds=4)
    assert len(history) == 5 and history[-1] > min(history)  # the later rounds did worse ...
    assert _sphere_folds(P2, F) == min(history) <= before  # ... and the best round is what comes back


def test_the_command_line_passes_the_rounds(tmp_path):
    Vs, Fs = icosphere(2)
    Vt, Ft = icosphere(3)
    save(MeshSequence(Vs[None], Fs), tmp_path / "src.npz")
    save(MeshSequence((Vt * [1.4, 1.0, 0.8])[None], Ft), tmp_path / "tgt.npz")
    d = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    (tmp_path / "m.json").write_text(json.dumps({"markers": {f"m{i}": [int(np.argmax(Vs @ x)), int(np.argmax(Vt @ x))]
                                                             for i, x in enumerate(d)}}))
    base = ["-q", "correspond", str(tmp_path / "src.npz"), str(tmp_path / "tgt.npz"), "--markers", str(tmp_path / "m.json")]
    assert main(base + ["-o", str(tmp_path / "a.npz"), "--repair", "smooth", "--repair-rounds", "0",
                        "--report", str(tmp_path / "a.json")]) == 0
    r = json.loads((tmp_path / "a.json").read_text())
    assert r["untangle_folds"] == [r["folds_projected"]] == [r["folds"]] and r["untangle_moved"]["vertices"] == 0
    assert r["repair"] == "smooth" and r["surface_untangle"] is None
    assert main(base + ["-o", str(tmp_path / "c.npz"), "--repair", "none", "--report", str(tmp_path / "c.json")]) == 0
    r = json.loads((tmp_path / "c.json").read_text())
    assert r["untangle_folds"] == [r["folds_projected"]] == [r["folds"]] and r["repair"] == "none"
    assert main(base + ["-o", str(tmp_path / "d.npz"), "--repair", "sideways"]) == 2
    assert main(base + ["-o", str(tmp_path / "b.npz"), "--repair-rounds", "-1"]) == 2
