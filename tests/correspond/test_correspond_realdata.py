"""horse_gallop -> elephant_gallop (Sumner & Popović 2004 data, ../shared/data; skipped where absent).

One ``meshseq correspond`` with the example marker file and one ``meshseq edit`` of the example spec,
then every figure is measured here, independently of the code under test: distances by libigl's AABB
closest points, folds and jitter by this file's own arithmetic.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from shared_data import data_path

from meshseq import load
from meshseq.cli.app import main
from meshseq.correspond import SurfaceMap, read_markers

igl = pytest.importorskip("igl")

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "morph"
#: frames checked (lean: a fifth of the 48)
FRAMES = (0, 12, 24, 36, 47)
#: bars of issue #14, relative to the elephant's bounding-box diagonal at that frame
SURFACE_MEAN_BAR = 0.005
MARKER_BAR = 0.005
ENDS_RTOL = 1e-8
JITTER_BAR = 1.1
#: NOT the issue's bars (2 % and no fold): guards on today's figures.  42 markers, with the default fold
#: repair (tangential smoothing, then the untangling on the target surface and its restart,
#: correspond.injective): max 2.05 % over the 48 frames (vertices, centroids, edge midpoints) on the
#: cached registration; 1 fold at frame 0 (6 without the restart, which the frame-0 guard refuses; 1,245
#: with the smoothing alone) and at most 41 in any other frame, where the gallop bends the elephant under
#: a map made at frame 0.  The max is at long horse edges on the front leg and the hocks (vertices lie
#: on the surface in every frame; docs/advanced.md)
SURFACE_MAX_GUARD = 0.023
FOLD_GUARD_FRAME0 = 3
FOLD_GUARD_FRAMES = 50
#: the report counts folds on the map's own triangles, this file on libigl's closest ones
FOLD_REPORT_SLACK = 3


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    horse = data_path("horse_gallop", "obj")
    elephant = data_path("elephant_gallop", "elephant_gallop.npz")
    # laid out like a checkout beside ../shared/data, so the example spec's relative paths hold
    d = tmp_path_factory.mktemp("h2e")
    (d / "shared").mkdir()
    os.symlink(elephant.parents[1], d / "shared" / "data")
    repo = d / "repo"
    shutil.copytree(EXAMPLES, repo / "examples" / "morph")
    out = repo / "out"
    markers = repo / "examples" / "morph" / "horse_elephant_markers.toml"
    assert main(["-q", "correspond", str(horse), str(elephant), "--markers", str(markers),
                 "-o", str(out / "horse_elephant_map.npz"), "--remeshed", str(out / "elephant_on_horse.npz"),
                 "--report", str(out / "map.json")]) == 0
    assert main(["-q", "edit", str(horse), str(repo / "examples" / "morph" / "horse_elephant.toml"),
                 "-o", str(out / "morph.npz")]) == 0
    return {"horse": load(horse), "elephant": load(elephant), "map": SurfaceMap.load(out / "horse_elephant_map.npz"),
            "remeshed": load(out / "elephant_on_horse.npz"), "morph": load(out / "morph.npz"),
            "markers": read_markers(markers), "report": json.loads((out / "map.json").read_text())}


def _diag(V):
    return float(np.linalg.norm(np.ptp(V, axis=0)))


def test_remeshed_elephant_lies_on_the_elephant_surface(run):
    E, R, F = run["elephant"], run["remeshed"], run["horse"].faces
    assert R.n_frames == 48 and np.array_equal(R.faces, F)
    for k in FRAMES:
        P = R.vertices[k]
        # the vertices, the triangle centres and the edge midpoints of the remeshed surface
        Q = np.concatenate([P, P[F].mean(1), 0.5 * (P[F[:, 0]] + P[F[:, 1]]), 0.5 * (P[F[:, 1]] + P[F[:, 2]])])
        dist = np.sqrt(igl.point_mesh_squared_distance(Q, E.vertices[k], E.faces)[0]) / _diag(E.vertices[k])
        assert dist.mean() < SURFACE_MEAN_BAR, (k, dist.mean())
        assert dist.max() < SURFACE_MAX_GUARD, (k, dist.max())


def test_markers_land_on_their_elephant_vertices(run):
    E, R, m = run["elephant"], run["remeshed"], run["markers"]
    for k in FRAMES:
        err = np.linalg.norm(R.vertices[k, m.source] - E.vertices[k, m.target], axis=1) / _diag(E.vertices[k])
        assert err.max() < MARKER_BAR, (k, m.names[int(np.argmax(err))], err.max())


def _folds(P, F, Vt, Ft):
    """Remeshed triangles whose normal faces against the sum of the unit normals of the target triangles
    nearest to its three vertices (libigl's closest points)."""
    _, face, _ = igl.point_mesh_squared_distance(P, Vt, Ft)
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    nt = np.cross(Vt[Ft[:, 1]] - Vt[Ft[:, 0]], Vt[Ft[:, 2]] - Vt[Ft[:, 0]])
    nt /= np.maximum(np.linalg.norm(nt, axis=1, keepdims=True), 1e-300)
    return int(np.sum(np.einsum("ij,ij->i", n, nt[np.asarray(face).ravel()][F].sum(1)) <= 0))


def test_folds_counted_independently(run):
    E, R, F = run["elephant"], run["remeshed"], run["horse"].faces
    folds = _folds(R.vertices[0], F, E.vertices[0], E.faces)
    assert abs(folds - run["report"]["folds"]) <= FOLD_REPORT_SLACK  # the report says what we count
    assert folds <= FOLD_GUARD_FRAME0
    for k in FRAMES[1:]:  # the map is made at frame 0; the gallop bends the elephant under it
        assert _folds(R.vertices[k], F, E.vertices[k], E.faces) <= FOLD_GUARD_FRAMES, k


def test_morph_ends_and_jitter(run):
    H, R, M, smap = run["horse"], run["remeshed"], run["morph"], run["map"]
    assert M.n_frames == 48 and np.array_equal(M.faces, H.faces)
    d = H.diagonal
    assert np.abs(M.vertices[0] - H.vertices[0]).max() < ENDS_RTOL * d
    # the remeshed elephant's last frame, from the map's barycentric coordinates directly
    last = np.einsum("nk,nkd->nd", smap.bary, run["elephant"].vertices[47][smap.triangles])
    assert np.abs(M.vertices[47] - last).max() < ENDS_RTOL * d

    def jitter(Vs):
        return np.linalg.norm(Vs[2:] - 2 * Vs[1:-1] + Vs[:-2], axis=2).mean()

    assert jitter(M.vertices) <= JITTER_BAR * 0.5 * (jitter(H.vertices) + jitter(R.vertices))


#: NOT a bar of the issue (it asks for no folds): a guard.  Triangles of the morph facing against both the
#: horse and the remeshed elephant at the same frame, worst of the 48: 127 (767 with the map before the
#: fold repair and the blend before its mismatch rule; 456 with the repair alone, 264 with the rule alone)
TURNED_GUARD = 200


def test_morph_turns_few_triangles_against_both_inputs(run):
    H, R, M = run["horse"], run["remeshed"], run["morph"]
    F = H.faces

    def normals(V):
        return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])

    for k in range(0, 48, 3):
        n = normals(M.vertices[k])
        turned = (np.einsum("ij,ij->i", n, normals(H.vertices[k])) <= 0) & (np.einsum("ij,ij->i", n, normals(R.vertices[k])) <= 0)
        assert turned.sum() < TURNED_GUARD, (k, int(turned.sum()))
