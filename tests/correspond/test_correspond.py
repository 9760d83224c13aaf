"""Correspondence building blocks: closest points, marker files, registration, surface maps.

Every check is against an independent computation: libigl's AABB closest points, dense sampling of a
triangle, a known analytic correspondence (a sphere mapped onto an ellipsoid).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshseq.correspond import Markers, SurfaceMap, correspond, read_markers, resample, write_markers
from meshseq.correspond.closest import SurfaceLocator, point_triangle
from meshseq.errors import ConstraintError, FormatError
from meshseq.sequence import MeshSequence
from meshhelpers import icosphere

igl = pytest.importorskip("igl")

#: exact geometric answers (closest points, marker positions) agree to this, relative to the diagonal
EXACT_RTOL = 1e-9
#: the registered sphere→ellipsoid map stays this close (relative to the diagonal) to the analytic one
ANALYTIC_RTOL = 0.03

SCALE = np.array([1.6, 1.0, 0.7])


def _fold_count(P, F, Vt, Ft, faces):
    """Independent fold count: remeshed triangles whose normal opposes the target normal at their vertices."""
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    nt = np.cross(Vt[Ft[:, 1]] - Vt[Ft[:, 0]], Vt[Ft[:, 2]] - Vt[Ft[:, 0]])
    nt = nt / np.linalg.norm(nt, axis=1, keepdims=True)
    return int(np.sum(np.einsum("ij,ij->i", n, nt[faces[F]].sum(1)) <= 0))


def test_point_triangle_matches_dense_sampling(rng):
    A, B, C = rng.normal(size=(3, 50, 3))
    P = rng.normal(size=(50, 3)) * 2
    Q, W = point_triangle(P, A, B, C)
    assert np.allclose(W.sum(1), 1) and W.min() >= -1e-12
    assert np.allclose(Q, W[:, :1] * A + W[:, 1:2] * B + W[:, 2:] * C)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    for i in range(50):
        S = A[i] + u[:, None] * (B[i] - A[i]) + v[:, None] * (C[i] - A[i])
        dense = np.linalg.norm(S - P[i], axis=1).min()
        ours = np.linalg.norm(Q[i] - P[i])
        assert ours <= dense + 1e-12 and dense - ours < 0.02 * np.linalg.norm(B[i] - A[i])


def test_degenerate_triangle_is_a_segment():
    A, B = np.array([[0.0, 0, 0]]), np.array([[2.0, 0, 0]])
    Q, W = point_triangle(np.array([[1.0, 1, 0]]), A, B, B)
    assert np.allclose(Q, [[1, 0, 0]])


@pytest.mark.parametrize("backend", ["kdtree", "igl"])
def test_surface_locator_is_exact(backend, rng):
    V, F = icosphere(3)
    V = V * SCALE
    P = V[rng.integers(0, len(V), 300)] * rng.uniform(0.7, 1.3, size=(300, 1)) + rng.normal(scale=0.05, size=(300, 3))
    f, W, Q, d = SurfaceLocator(V, F).query(P, backend=backend)
    s, i, c = igl.point_mesh_squared_distance(P, V, F)
    assert np.abs(d - np.sqrt(s)).max() < EXACT_RTOL
    assert np.abs(np.einsum("ij,ijk->ik", W, V[F[f]]) - Q).max() < EXACT_RTOL


def test_marker_files_round_trip_and_errors(tmp_path):
    m = Markers(["nose", "tail"], np.array([3, 7]), np.array([10, 2]))
    write_markers(tmp_path / "m.toml", m, "a comment")
    back = read_markers(tmp_path / "m.toml")
    assert back.names == ["nose", "tail"] and back.source.tolist() == [3, 7] and back.target.tolist() == [10, 2]
    (tmp_path / "m.json").write_text(json.dumps({"markers": {"nose": [3, 10]}}))
    assert read_markers(tmp_path / "m.json").target.tolist() == [10]
    (tmp_path / "bad.toml").write_text("[markers]\nnose = [3]\n")
    with pytest.raises(FormatError, match="markers.nose: expected"):
        read_markers(tmp_path / "bad.toml")
    (tmp_path / "dup.toml").write_text("[markers]\na = [3, 1]\nb = [3, 2]\n")
    with pytest.raises(FormatError, match="same source vertex"):
        read_markers(tmp_path / "dup.toml")
    (tmp_path / "none.json").write_text("{}")
    with pytest.raises(FormatError, match="table 'markers'"):
        read_markers(tmp_path / "none.json")
    with pytest.raises(FormatError, match="outside"):
        m.check(5, 100)


@pytest.fixture(scope="module")
def sphere_to_ellipsoid():
    Vs, Fs = icosphere(3)
    Vt, Ft = icosphere(4)
    rng = np.random.default_rng(7)
    # another connectivity: the finer sphere, its vertices slid a little along the surface
    Vt = Vt + rng.normal(scale=0.01, size=Vt.shape)
    Vt = Vt / np.linalg.norm(Vt, axis=1, keepdims=True) * SCALE
    src = MeshSequence(Vs[None], Fs, name="sphere")
    tgt = MeshSequence(Vt[None], Ft, name="ellipsoid")
    # markers: the source vertices nearest to 8 directions, and the target vertices nearest their images
    dirs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 1], [-1, 1, -1.0]])
    s_ids = [int(np.argmax(Vs @ d)) for d in dirs]
    t_ids = [int(np.argmin(np.linalg.norm(Vt - Vs[i] * SCALE, axis=1))) for i in s_ids]
    markers = Markers([f"m{i}" for i in range(len(dirs))], np.array(s_ids), np.array(t_ids))
    return src, tgt, markers, correspond(src, tgt, markers)


def test_sphere_maps_onto_ellipsoid(sphere_to_ellipsoid):
    src, tgt, markers, smap = sphere_to_ellipsoid
    Vs, Vt, Ft = src.vertices[0], tgt.vertices[0], tgt.faces
    diag = float(np.linalg.norm(np.ptp(Vt, 0)))
    P = smap.apply(Vt)
    # on the target surface (independent AABB query), markers where they were asked to be
    assert np.sqrt(igl.point_mesh_squared_distance(P, Vt, Ft)[0]).max() < EXACT_RTOL * diag
    assert np.linalg.norm(P[markers.source] - Vt[markers.target], axis=1).max() < EXACT_RTOL * diag
    # close to the analytic correspondence p -> S p (projected onto the polyhedron)
    _, _, truth = igl.point_mesh_squared_distance(Vs * SCALE, Vt, Ft)
    assert np.linalg.norm(P - truth, axis=1).max() < ANALYTIC_RTOL * diag
    faces = np.array([np.where((Ft == t).all(1))[0][0] if (Ft == t).all(1).any() else -1 for t in smap.triangles[:5]])
    assert (faces >= 0).all()
    # no folds, counted independently, and the report agrees
    _, fid, _ = igl.point_mesh_squared_distance(P, Vt, Ft)
    assert _fold_count(P, src.faces, Vt, Ft, np.asarray(fid).ravel()) == 0 == smap.report["folds"]
    assert smap.report["marker_error"]["max"] < EXACT_RTOL


def test_map_file_round_trip_and_resample(tmp_path, sphere_to_ellipsoid):
    src, tgt, _, smap = sphere_to_ellipsoid
    smap.save(tmp_path / "map.npz")
    back = SurfaceMap.load(tmp_path / "map.npz")
    assert np.array_equal(back.triangles, smap.triangles) and np.array_equal(back.bary, smap.bary)
    assert back.report["folds"] == smap.report["folds"]
    # resampling a moving target: each frame through the same barycentric coordinates
    Vt = tgt.vertices[0]
    uvs = np.zeros((tgt.n_faces, 3, 2))  # per face corner of the target: meaningless on the source faces
    moving = tgt.replace(vertices=np.stack([Vt, Vt * 2 + 1]), uvs=uvs, groups={"cap": np.arange(5)})
    out = resample(moving, back)
    assert out.n_vertices == src.n_vertices and np.array_equal(out.faces, src.faces)
    assert out.uvs is None and out.normals is None and out.groups == {}
    assert np.abs(out.vertices[1] - (out.vertices[0] * 2 + 1)).max() < 1e-12
    with pytest.raises(ConstraintError, match="made for a target of"):
        back.apply(np.zeros((5, 3)))
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    with pytest.raises(FormatError, match="x.npz"):
        SurfaceMap.load(tmp_path / "x.npz")


def test_too_few_markers_is_explained(sphere_to_ellipsoid):
    src, tgt, m, _ = sphere_to_ellipsoid
    with pytest.raises(ConstraintError, match="at least 4 markers"):
        correspond(src, tgt, Markers(m.names[:2], m.source[:2], m.target[:2]))


def test_a_stiffer_identity_stage_resists_the_stretch(sphere_to_ellipsoid):
    src, tgt, m, _ = sphere_to_ellipsoid
    soft = correspond(src, tgt, m, stages=[(1.0, 2, 1e-3)]).report["registration"]
    stiff = correspond(src, tgt, m, stages=[(1.0, 2, 10.0)]).report["registration"]
    assert len(soft) == len(stiff) == 2  # the markers-only solve, then the one stage
    assert stiff[-1]["mean"] > 2 * soft[-1]["mean"]


def test_registration_report_counts_flipped_triangles(sphere_to_ellipsoid):
    from meshseq.correspond.register import Registration

    src, tgt, m, smap = sphere_to_ellipsoid
    # the sphere stretched onto the ellipsoid keeps every triangle facing out, at every stage but the first
    assert [r["flipped"] for r in smap.report["registration"][1:]] == [0] * (len(smap.report["registration"]) - 1)
    # independent of the registration: the ellipsoid's own vertices, with the faces reversed or not
    Vt, Ft = tgt.vertices[0], tgt.faces
    reg = Registration(Vt, Ft, Vt, Ft)
    assert reg._flipped(Vt / reg.unit).sum() == 0
    rev = Registration(Vt, Ft[:, ::-1], Vt, Ft)
    assert rev._flipped(Vt / rev.unit).sum() == len(Ft)
