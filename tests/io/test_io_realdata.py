"""The shared real data (../shared/data) through every reader, and back through the writers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from iohelpers import data_path

from meshseq import MeshWarning
from meshseq.io import load, save
from meshseq.io.obj import sequence_files

pytestmark = pytest.mark.realdata

#: the Dem Bones Alembic and its npz copy agree to this (both store float32)
DEMBONES_ATOL = 1e-5
#: the Alembic parent Xform's translation (README of the data)
DEMBONES_OFFSET = np.array([0.0, 0.385, 0.0])


def _quiet_load(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        return load(*args, **kwargs)


def _sizes(seq):
    return seq.n_frames, seq.n_vertices, seq.n_faces


def test_horse_gallop_obj_folder():
    folder = data_path("horse_gallop", "obj")
    seq = _quiet_load(folder)
    assert _sizes(seq) == (48, 8431, 16843) and seq.name == "horse_gallop"
    first = _quiet_load(folder / "0001.obj")
    np.testing.assert_array_equal(seq.vertices[0], first.vertices[0])
    # the glob and the printf pattern list the same files in the same (natural) order
    files = sequence_files(folder)
    assert files[0].name == "0001.obj" and files[-1].name == "0048.obj"
    assert sequence_files(str(folder / "*.obj")) == files == sequence_files(str(folder / "%04d.obj"))
    # two 24-frame cycles that agree closely (frames were read in order)
    assert np.abs(seq.vertices[:24] - seq.vertices[24:]).max() < 1e-3 * seq.diagonal
    assert np.abs(seq.vertices[:24] - seq.vertices[12:36]).max() > 1e-2 * seq.diagonal


def test_horse_obj_sequence_round_trip(tmp_path):
    seq = _quiet_load(str(data_path("horse_gallop", "obj") / "000[1-4].obj"))
    assert seq.n_frames == 4
    save(seq, tmp_path / "h")
    back = _quiet_load(tmp_path / "h")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)


def test_crane_pc2_with_faces_beside():
    seq = _quiet_load(data_path("crane", "crane.pc2"))
    assert _sizes(seq) == (175, 10002, 20000) and seq.fps == 30
    obj = _quiet_load(data_path("crane", "crane.obj"))
    np.testing.assert_array_equal(seq.faces, obj.faces)
    # the OBJ is frame 0 of the cache, printed with 6 decimals
    np.testing.assert_allclose(seq.vertices[0], obj.vertices[0], atol=5e-6)


def test_crane_pc2_round_trip_bit_exact(tmp_path):
    src = data_path("crane", "crane.pc2")
    seq = _quiet_load(src)
    save(seq, tmp_path / "crane.pc2", sidecar=False)
    assert (tmp_path / "crane.pc2").read_bytes() == src.read_bytes()
    np.testing.assert_array_equal(_quiet_load(tmp_path / "crane.pc2").vertices, seq.vertices)


def test_elastic_cow_mdd():
    seq = _quiet_load(data_path("elastic_cow", "elastic_cow.mdd"))
    assert _sizes(seq) == (204, 2904, 5804) and seq.fps == 25


def test_elastic_cow_mdd_round_trip_bit_exact(tmp_path):
    src = data_path("elastic_cow", "elastic_cow.mdd")
    seq = _quiet_load(src)
    save(seq, tmp_path / "cow.mdd")
    assert (tmp_path / "cow.mdd").read_bytes() == src.read_bytes()


def test_dembones_alembic_matches_npz():
    abc = data_path("dembones_bone", "Bone_Anim.abc")
    world = _quiet_load(abc)
    local = _quiet_load(abc, local=True)
    ref = _quiet_load(data_path("dembones_bone", "dembones_bone.npz"))
    assert _sizes(world) == (400, 754, 1504) and world.fps == 24
    assert _sizes(ref) == (400, 754, 1504)
    np.testing.assert_array_equal(world.faces, ref.faces)  # quads reversed to counter-clockwise, then fanned
    np.testing.assert_allclose(local.vertices, ref.vertices, atol=DEMBONES_ATOL, rtol=0)
    np.testing.assert_allclose(world.vertices - DEMBONES_OFFSET, ref.vertices, atol=1e-3, rtol=0)
    shift = (world.vertices - local.vertices).reshape(-1, 3)
    np.testing.assert_allclose(shift, np.broadcast_to(shift[0], shift.shape), atol=DEMBONES_ATOL)
    np.testing.assert_allclose(shift[0], DEMBONES_OFFSET, atol=1e-3)


def test_dembones_quads_warn():
    with pytest.warns(MeshWarning, match="752 polygon"):
        load(data_path("dembones_bone", "Bone_Anim.abc"))


def test_elephant_npz():
    seq = _quiet_load(data_path("elephant_gallop", "elephant_gallop.npz"))
    assert _sizes(seq) == (48, 42321, 84638)
    assert seq.vertices.dtype == np.float64 and seq.faces.dtype == np.int64


def test_horse_collapse_npz():
    assert _sizes(_quiet_load(data_path("horse_collapse", "horse_collapse.npz"))) == (53, 8431, 16843)


@pytest.mark.parametrize(
    "name, n",
    [
        ("armadillo.obj", None),
        ("bunny.off", 3485),
        ("camelhead.off", None),
        ("cheburashka.off", None),
        ("decimated-knight.off", None),
        ("elephant.obj", None),
        ("fertility.off", None),
    ],
)
def test_static_meshes(name, n):
    seq = _quiet_load(data_path("static", name))
    assert seq.n_frames == 1 and seq.n_faces > 0
    if n is not None:
        assert seq.n_vertices == n


@pytest.mark.parametrize("ext", ["npz", "usdc", "glb", "abc", "ply"])
def test_cow_through_every_writer(tmp_path, ext):
    seq = _quiet_load(data_path("elastic_cow", "elastic_cow.mdd"))
    seq = seq[:1] if ext == "ply" else seq[:30]
    if ext == "usdc":
        pytest.importorskip("pxr")
    if ext == "glb":
        pytest.importorskip("pygltflib")
    if ext == "abc":
        pytest.importorskip("alembic3d")
    save(seq, tmp_path / f"cow.{ext}")
    back = _quiet_load(tmp_path / f"cow.{ext}")
    assert _sizes(back) == _sizes(seq)
    np.testing.assert_array_equal(back.faces, seq.faces)
    # the cow is float32 already: every format gives it back exactly, glTF to float32 rounding of displacements
    atol = 1e-6 if ext == "glb" else 0
    np.testing.assert_allclose(back.vertices, seq.vertices, atol=atol, rtol=0)
