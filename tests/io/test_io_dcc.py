"""What DCC tools need from a file: units, up axis, start frame, fps, groups, UVs and normals.

Our output is read back with the format's own reference reader where one is installed here
(usd-core's ``UsdGeom`` for USD; Blender's readers are in ``tests/blender``), and files written by
that reader's library are read by meshseq.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from gltfhelpers import VALIDATE_JS, check_gltf_rules, validator_dir
from iohelpers import SEED, as_float32, grid_sequence

from meshseq import FormatError, MeshSequence, UsageError
from meshseq.io import load, save

#: float32 storage: an error of one float32 ulp of unit-sized values
F32_ATOL = 2e-7


def dcc_sequence(T=4, up="+Z", mpu=0.01, start=12.0) -> MeshSequence:
    """A float32-exact grid with scene attributes, one group and per-corner UVs and normals."""
    seq = as_float32(grid_sequence(n_frames=T))
    rng = np.random.default_rng(SEED)
    uvs = rng.random((seq.n_faces, 3, 2)).astype(np.float32).astype(np.float64)
    N = rng.standard_normal((T, seq.n_faces, 3, 3)).astype(np.float32).astype(np.float64)
    return seq.replace(up=up, meters_per_unit=mpu, start_frame=start, uvs=uvs, normals=N,
                       groups={"left": [0, 4, 8], "top": [8, 9, 10, 11]})


# --- the sequence attributes ------------------------------------------------------------------
def test_attributes_validated_once_with_clear_errors():
    seq = grid_sequence(n_frames=2)
    assert (seq.up, seq.meters_per_unit, seq.start_frame, seq.uvs, seq.normals) == ("+Y", 1.0, 0.0, None, None)
    assert seq.replace(up="z").up == "+Z"
    with pytest.raises(UsageError, match=r"up: expected one of \+X -X \+Y -Y \+Z -Z, got 'up'"):
        seq.replace(up="up")
    with pytest.raises(UsageError, match="meters_per_unit: expected a positive number"):
        seq.replace(meters_per_unit=0)
    with pytest.raises(FormatError, match=r"uvs: expected \(12, 3, 2\)"):
        seq.replace(uvs=np.zeros((12, 2)))
    with pytest.raises(FormatError, match=r"normals: expected \(2, 12, 3, 3\)"):
        seq.replace(normals=np.zeros((12, 3, 3)))


def test_new_positions_drop_normals_slices_keep_them_and_shift_the_start_frame():
    seq = dcc_sequence(T=4)
    assert seq.replace(vertices=seq.vertices + 1).normals is None
    assert seq.replace(vertices=seq.vertices + 1).uvs is not None
    part = seq[1:3]
    assert part.start_frame == seq.start_frame + 1
    np.testing.assert_array_equal(part.normals, seq.normals[1:3])
    assert seq.copy().up == "+Z" and seq.copy().uvs is not seq.uvs
    info = seq.summary()
    assert (info["up"], info["meters_per_unit"], info["start_frame"], info["uvs"], info["normals"]) == ("+Z", 0.01, 12.0, True, True)


def test_npz_keeps_everything_exactly(tmp_path):
    seq = dcc_sequence()
    save(seq, tmp_path / "s.npz")
    back = load(tmp_path / "s.npz")
    assert (back.up, back.meters_per_unit, back.start_frame) == ("+Z", 0.01, 12.0)
    np.testing.assert_array_equal(back.uvs, seq.uvs)
    np.testing.assert_array_equal(back.normals, seq.normals)


# --- USD: read by usd-core's UsdGeom ----------------------------------------------------------
def test_usd_written_is_what_usdgeom_reads(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    seq = dcc_sequence()
    save(seq, tmp_path / "s.usdc")
    stage = Usd.Stage.Open(str(tmp_path / "s.usdc"))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.StageHasAuthoredMetersPerUnit(stage) and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 24
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (12, 15)
    mesh = UsdGeom.Mesh(stage.GetDefaultPrim())
    assert list(mesh.GetPointsAttr().GetTimeSamples()) == [12, 13, 14, 15]
    for k in range(seq.n_frames):
        P = np.asarray(mesh.GetPointsAttr().Get(12 + k), np.float64)
        np.testing.assert_array_equal(P, seq.vertices[k])
        N = np.asarray(mesh.GetNormalsAttr().Get(12 + k), np.float64).reshape(-1, 3, 3)
        np.testing.assert_array_equal(N, seq.normals[k])
    assert mesh.GetNormalsInterpolation() == UsdGeom.Tokens.faceVarying
    st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying and str(st.GetTypeName()) == "texCoord2f[]"
    np.testing.assert_array_equal(np.asarray(st.Get(), np.float64).reshape(-1, 3, 2), seq.uvs)
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    np.testing.assert_array_equal(idx, seq.faces)
    assert list(mesh.GetPrim().GetAttribute("meshseq:group:top").Get()) == [8, 9, 10, 11]
    back = load(tmp_path / "s.usdc")
    assert (back.up, back.meters_per_unit, back.start_frame, back.fps) == ("+Z", 0.01, 12.0, 24.0)
    np.testing.assert_array_equal(back.uvs, seq.uvs)
    np.testing.assert_array_equal(back.normals, seq.normals)


def test_usd_default_is_metres_y_up(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    save(grid_sequence(n_frames=2), tmp_path / "s.usda")
    stage = Usd.Stage.Open(str(tmp_path / "s.usda"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == "Y"
    assert "metersPerUnit = 1" in (tmp_path / "s.usda").read_text()


def test_usd_from_another_tool_quads_indexed_uvs_and_vertex_normals(tmp_path):
    """A stage authored with pxr as a DCC would: Z up, centimetres, quads, indexed UVs, unauthored time range."""
    pytest.importorskip("pxr")
    from pxr import Sdf, Usd, UsdGeom, Vt

    path = tmp_path / "dcc.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(25)
    mesh = UsdGeom.Mesh.Define(stage, "/World/quad")
    P = np.array([[0, 0, 0], [2, 0, 0], [2, 3, 0], [0, 3, 0]], np.float32)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    for t in (101, 102):
        mesh.CreatePointsAttr().Set(Vt.Vec3fArray.FromNumpy(P + (t - 101)), t)
    st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                          UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray.FromNumpy(np.array([[0, 0], [1, 1]], np.float32)))
    st.SetIndices(Vt.IntArray([0, 1, 1, 0]))
    mesh.CreateNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(np.tile(np.float32([0, 0, 1]), (4, 1))))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    stage.GetRootLayer().Save()
    with pytest.warns(UserWarning, match="fan-triangulated"):
        seq = load(path)
    assert (seq.up, seq.meters_per_unit, seq.start_frame, seq.fps) == ("+Z", 0.01, 101.0, 25.0)
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3]])
    corner_uv = np.array([[0, 0], [1, 1], [1, 1], [0, 0]], float)  # flattened from the indices
    np.testing.assert_array_equal(seq.uvs, corner_uv[[[0, 1, 2], [0, 2, 3]]])
    np.testing.assert_array_equal(seq.normals, np.broadcast_to([0.0, 0, 1], (2, 2, 3, 3)))


# --- point caches: start frame and fps --------------------------------------------------------
def test_pc2_start_frame_in_the_header_and_fps_up_in_the_sidecar(tmp_path):
    seq = dcc_sequence(start=7.0).replace(uvs=None, normals=None)
    save(seq, tmp_path / "s.pc2")
    head = struct.unpack("<12siiffi", (tmp_path / "s.pc2").read_bytes()[:32])
    assert head[3:5] == (7.0, 1.0)  # start frame, sampling
    assert json.loads((tmp_path / "s.pc2.json").read_text()) == {"fps": 24.0, "up": "+Z"}
    back = load(tmp_path / "s.pc2")
    assert (back.start_frame, back.fps, back.up) == (7.0, 24.0, "+Z")
    (tmp_path / "s.pc2.json").write_text('{"fps": 12}')  # an older sidecar: fps only
    assert (load(tmp_path / "s.pc2").fps, load(tmp_path / "s.pc2").up) == (12.0, "+Y")
    (tmp_path / "s.pc2.json").write_text('{"fps": 12, "up": "sideways"}')
    with pytest.raises(FormatError, match=r"s\.pc2\.json.*'up' one of"):
        load(tmp_path / "s.pc2")


def test_pc2_sampling_other_than_one_frame_sets_the_fps(tmp_path):
    seq = grid_sequence(n_frames=3)
    save(seq, tmp_path / "s.pc2", sidecar=False)
    data = bytearray((tmp_path / "s.pc2").read_bytes())
    data[24:28] = struct.pack("<f", 2.0)  # one sample every 2 scene frames
    (tmp_path / "s.pc2").write_bytes(bytes(data))
    assert load(tmp_path / "s.pc2").fps == 15.0


def test_mdd_start_frame_from_the_first_time(tmp_path):
    seq = grid_sequence(n_frames=3, fps=24).replace(start_frame=48)
    save(seq, tmp_path / "s.mdd")
    times = np.frombuffer((tmp_path / "s.mdd").read_bytes(), ">f4", count=3, offset=8)
    np.testing.assert_allclose(times, [2.0, 2 + 1 / 24, 2 + 2 / 24], rtol=1e-7)
    assert load(tmp_path / "s.mdd").start_frame == 48.0


def test_convert_up_option(tmp_path, capsys):
    from meshseq.cli.app import main

    save(grid_sequence(n_frames=2), tmp_path / "a.npz")
    assert main(["convert", str(tmp_path / "a.npz"), str(tmp_path / "b.usda"), "--up", "+Z"]) == 0
    assert 'upAxis = "Z"' in (tmp_path / "b.usda").read_text()
    capsys.readouterr()
    assert main(["convert", str(tmp_path / "a.npz"), str(tmp_path / "c.npz"), "--up", "north"]) == 2
    assert "error: up: expected one of +X -X +Y -Y +Z -Z, got 'north'" in capsys.readouterr().err


# --- OBJ: groups, UVs, normals ----------------------------------------------------------------
BLENDER_LIKE_OBJ = """# Blender-style export: objects, groups, UVs, normals, a quad
mtllib bar.mtl
o Bar
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
v 2 1 0
vn 0 0 1
vn 0 0 -1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
s 0
g tip
usemtl red
f 1/1/1 2/2/1 3/3/1 4/4/1
g root tip
f 2/5/2 5/1/2 6/2/2
f -5/3/2 -1/4/2 -3/5/2
"""


def test_obj_groups_uvs_and_normals_per_triangle_corner(tmp_path):
    path = tmp_path / "bar.obj"
    path.write_text(BLENDER_LIKE_OBJ)
    with pytest.warns(UserWarning, match="fan-triangulated"):
        seq = load(path)
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 3]])
    # "o Bar" covers no face by itself ("g tip" follows before any face)
    assert sorted(seq.groups) == ["root", "tip"]
    np.testing.assert_array_equal(seq.groups["tip"], [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(seq.groups["root"], [1, 3, 4, 5])
    vt = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]])
    np.testing.assert_array_equal(seq.uvs, vt[[[0, 1, 2], [0, 2, 3], [4, 0, 1], [2, 3, 4]]])
    assert seq.normals.shape == (1, 4, 3, 3)
    np.testing.assert_array_equal(seq.normals[0, :2], np.broadcast_to([0.0, 0, 1], (2, 3, 3)))
    np.testing.assert_array_equal(seq.normals[0, 2:], np.broadcast_to([0.0, 0, -1], (2, 3, 3)))


def test_obj_sequence_writes_groups_uvs_normals_back_exactly(tmp_path):
    seq = dcc_sequence().replace(groups={"strip": [0, 1, 4, 5], "one": [7], "top": [8, 9, 10, 11]})
    save(seq, tmp_path / "out")
    text = (tmp_path / "out" / "frame_0000.obj").read_text()
    assert "g strip\n" in text and "# meshseq:group one 7\n" in text  # a lone vertex is no face set
    back = load(tmp_path / "out")
    assert {k: v.tolist() for k, v in back.groups.items()} == {k: v.tolist() for k, v in seq.groups.items()}
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.uvs, seq.uvs)
    np.testing.assert_array_equal(back.normals, seq.normals)
    assert back.start_frame == 0  # OBJ has no start frame


def test_pc2_companion_obj_carries_the_groups(tmp_path):
    seq = dcc_sequence().replace(normals=None, groups={"left": [0, 4, 8]})
    save(seq, tmp_path / "s.pc2")
    back = load(tmp_path / "s.pc2")
    assert list(back.groups) == ["left"] and back.groups["left"].tolist() == [0, 4, 8]


# --- Y-up formats: glTF and Alembic -----------------------------------------------------------
def smooth_sequence(T=4) -> MeshSequence:
    """A float32-exact grid whose UVs and unit normals are one per vertex (what glTF can hold)."""
    seq = as_float32(grid_sequence(n_frames=T))
    rng = np.random.default_rng(SEED + 1)
    uv = rng.random((seq.n_vertices, 2)).astype(np.float32).astype(np.float64)
    N = rng.standard_normal((T, seq.n_vertices, 3))
    N = (N / np.linalg.norm(N, axis=2, keepdims=True)).astype(np.float32).astype(np.float64)
    return seq.replace(uvs=uv[seq.faces], normals=N[:, seq.faces], start_frame=3)


@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_gltf_uvs_normals_start_frame(tmp_path, ext):
    pytest.importorskip("pygltflib")
    seq = smooth_sequence()
    save(seq, tmp_path / f"s.{ext}")
    doc = check_gltf_rules(tmp_path / f"s.{ext}")
    assert set(doc["meshes"][0]["primitives"][0]["attributes"]) == {"POSITION", "NORMAL", "TEXCOORD_0"}
    back = load(tmp_path / f"s.{ext}")
    assert (back.up, back.start_frame) == ("+Y", 3.0)
    np.testing.assert_allclose(back.uvs, seq.uvs, atol=F32_ATOL)  # v is stored flipped, 1 - v
    np.testing.assert_allclose(back.normals, seq.normals, atol=F32_ATOL)


def test_gltf_leaves_out_what_it_cannot_hold_with_a_warning(tmp_path):
    pytest.importorskip("pygltflib")
    with pytest.warns(UserWarning, match="UVs not written: glTF holds one UV per vertex"):
        save(dcc_sequence().replace(normals=None), tmp_path / "s.glb")
    assert load(tmp_path / "s.glb").uvs is None


@pytest.mark.slow
def test_khronos_validator_on_uvs_and_normals(tmp_path):
    pytest.importorskip("pygltflib")
    import subprocess

    pkg = validator_dir()
    save(smooth_sequence(), tmp_path / "v.glb")
    (tmp_path / "validate.js").write_text(VALIDATE_JS)
    out = subprocess.run(["node", str(tmp_path / "validate.js"), str(pkg), str(tmp_path / "v.glb")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    issues = json.loads(out.stdout)
    assert issues["numErrors"] == issues["numWarnings"] == 0, issues["messages"][:5]
    # the one info: no material samples a texture through TEXCOORD_0 (we write no materials)
    assert [m["code"] for m in issues["messages"]] == ["UNUSED_OBJECT"]


@pytest.mark.parametrize("ext", ["abc", "glb"])
def test_a_z_up_sequence_is_written_y_up_exactly(tmp_path, ext):
    pytest.importorskip("alembic3d" if ext == "abc" else "pygltflib")
    seq = smooth_sequence().replace(up="+Z")
    save(seq, tmp_path / f"s.{ext}")
    back = load(tmp_path / f"s.{ext}")
    assert back.up == "+Y"
    x, y, z = np.moveaxis(seq.vertices, -1, 0)
    atol = 0 if ext == "abc" else 1e-7  # glTF frames are base + displacement
    np.testing.assert_allclose(back.vertices, np.stack([x, z, -y], axis=-1), rtol=0, atol=atol)


def test_alembic_uvs_normals_start_frame(tmp_path):
    pytest.importorskip("alembic3d")
    seq = dcc_sequence(up="+Y")
    save(seq, tmp_path / "s.abc")
    back = load(tmp_path / "s.abc")
    assert (back.up, back.start_frame, back.fps) == ("+Y", 12.0, 24.0)
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.uvs, seq.uvs)
    np.testing.assert_array_equal(back.normals, seq.normals)


@pytest.mark.realdata
def test_dem_bones_start_frame_and_fps_through_usd_and_pc2(tmp_path):
    """The Dem Bones tube (Alembic, samples from 1/24 s) keeps start frame 1 and 24 fps through USD and PC2."""
    pytest.importorskip("alembic3d")
    pytest.importorskip("pxr")
    import warnings as _w

    from pxr import Usd, UsdGeom
    from shared_data import data_path

    with _w.catch_warnings():
        _w.simplefilter("ignore", UserWarning)
        tube = load(data_path("dembones_bone", "Bone_Anim.abc"), local=True)  # float32 as stored
    assert (tube.start_frame, tube.fps, tube.up, tube.n_frames) == (1.0, 24.0, "+Y", 400)
    save(tube, tmp_path / "t.usdc")
    stage = Usd.Stage.Open(str(tmp_path / "t.usdc"))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (1, 400, 24)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == "Y"
    P = np.asarray(UsdGeom.Mesh(stage.GetDefaultPrim()).GetPointsAttr().Get(400), np.float64)
    np.testing.assert_array_equal(P, tube.vertices[-1])
    save(tube, tmp_path / "t.pc2")
    back = load(tmp_path / "t.pc2")
    assert (back.start_frame, back.fps) == (1.0, 24.0)
    np.testing.assert_array_equal(back.vertices, tube.vertices)


def test_an_edit_keeps_uvs_groups_and_scene_attributes_and_drops_stale_normals():
    import meshseq

    bar = meshseq.datasets.load("twist_bar", frames=6)
    rng = np.random.default_rng(SEED)
    bar = bar.replace(uvs=rng.random((bar.n_faces, 3, 2)), normals=rng.random((6, bar.n_faces, 3, 3)),
                      up="+Z", start_frame=10, meters_per_unit=0.01)
    spec = {"version": 1, "handles": {"b": {"group": "bottom"}, "t": {"group": "top"}},
            "keyframes": [{"frame": 3, "handles": {"t": {"translate": [0.1, 0, 0]}}}]}
    out = meshseq.edit(bar, spec)
    np.testing.assert_array_equal(out.uvs, bar.uvs)
    assert out.normals is None and list(out.groups) == list(bar.groups)
    assert (out.up, out.start_frame, out.meters_per_unit) == ("+Z", 10.0, 0.01)
