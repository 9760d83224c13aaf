"""trimesh interop: MeshSequence.from_trimesh / to_trimesh, and a clear error for MeshSequence(trimesh_mesh)."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import FormatError, MeshSequence, UsageError

trimesh = pytest.importorskip("trimesh")


def _frames(T=3):
    box = trimesh.creation.box(extents=(1, 2, 3))
    rng = np.random.default_rng(5)
    uv = rng.random((len(box.vertices), 2))
    out = []
    for k in range(T):
        V = box.vertices * (1 + 0.1 * k) + [k, 0, 0]
        out.append(trimesh.Trimesh(V, box.faces, process=False, visual=trimesh.visual.TextureVisuals(uv=uv)))
    return out, uv


def test_from_trimesh_list_and_back():
    meshes, uv = _frames()
    seq = MeshSequence.from_trimesh(meshes, fps=12, name="box")
    assert (seq.n_frames, seq.n_vertices, seq.n_faces, seq.fps) == (3, 8, 12, 12.0)
    for k, m in enumerate(meshes):
        np.testing.assert_array_equal(seq.vertices[k], m.vertices)
    np.testing.assert_array_equal(seq.faces, meshes[0].faces)
    np.testing.assert_array_equal(seq.uvs, uv[seq.faces])
    back = seq.to_trimesh(2)
    np.testing.assert_array_equal(back.vertices, meshes[2].vertices)
    np.testing.assert_array_equal(back.faces, meshes[2].faces)
    np.testing.assert_array_equal(back.visual.uv, uv)
    assert back.metadata["name"] == "box"
    assert MeshSequence.from_trimesh(meshes[0]).n_frames == 1


def test_meshes_that_differ_and_a_mesh_given_as_vertices():
    meshes, _ = _frames()
    other = trimesh.Trimesh(meshes[1].vertices, meshes[1].faces[:, ::-1], process=False)
    with pytest.raises(FormatError, match="mesh 1: faces differ from mesh 0"):
        MeshSequence.from_trimesh([meshes[0], other])
    with pytest.raises(UsageError, match=r"vertices: got a Trimesh; build the sequence with MeshSequence\.from_trimesh"):
        MeshSequence(meshes[0], meshes[0].faces)
    with pytest.raises(UsageError, match="list of meshes"):
        MeshSequence(meshes, meshes[0].faces)
    with pytest.raises(UsageError, match="item 1: expected a trimesh.Trimesh"):
        MeshSequence.from_trimesh([meshes[0], "x"])
