"""Scene formats: USD, glTF/GLB (with a checker for the Khronos validator's key rules) and Alembic."""

from __future__ import annotations

import base64
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from gltfhelpers import VALIDATE_JS, check_gltf_rules, validator_dir
from iohelpers import as_float32, grid_sequence

from meshseq import FormatError, MeshSequence, UsageError
from meshseq.io import load, save

#: glTF rebuilds frame k as float32 base + float32 displacement: error below a few float32 ulps of the coordinates
GLTF_ATOL = 4 * float(np.finfo(np.float32).eps)


def _seq(T=6):
    seq = as_float32(grid_sequence(T, fps=24))
    return seq.replace(groups={"edge": [0, 1, 2, 3]})


# -- USD -----------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["usda", "usdc", "usd"])
def test_usd_round_trip_exact_for_float32(tmp_path, ext):
    pytest.importorskip("pxr")
    seq = _seq()
    save(seq, tmp_path / f"s.{ext}")
    back = load(tmp_path / f"s.{ext}")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == 24 and back.name == "grid"
    np.testing.assert_array_equal(back.groups["edge"], [0, 1, 2, 3])


def test_usd_keeps_a_name_that_is_not_a_prim_name(tmp_path):
    pytest.importorskip("pxr")
    seq = _seq(2).replace(name="take 2: run")
    save(seq, tmp_path / "n.usda")
    assert load(tmp_path / "n.usda").name == "take 2: run"
    assert 'def Mesh "take_2__run"' in (tmp_path / "n.usda").read_text()


def test_usd_stage_metadata(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    seq = _seq(5)
    save(seq, tmp_path / "m.usda")
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    assert stage.GetTimeCodesPerSecond() == 24 and stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == 4
    mesh = UsdGeom.Mesh(stage.GetDefaultPrim())
    assert list(mesh.GetPointsAttr().GetTimeSamples()) == [0, 1, 2, 3, 4]
    assert set(np.asarray(mesh.GetFaceVertexCountsAttr().Get())) == {3}
    ext = np.asarray(mesh.GetExtentAttr().Get(2))
    np.testing.assert_allclose(ext, [seq.vertices[2].min(0), seq.vertices[2].max(0)], rtol=1e-6)


def test_usd_reads_polygons_transforms_prim_and_left_handed(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Gf, Usd, UsdGeom, Vt

    path = tmp_path / "hand.usda"
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(10)
    xf = UsdGeom.Xform.Define(stage, "/root")
    xf.AddTranslateOp().Set(Gf.Vec3d(0, 2, 0))
    UsdGeom.Mesh.Define(stage, "/root/other")
    m = UsdGeom.Mesh.Define(stage, "/root/quad")
    m.CreateFaceVertexCountsAttr([4])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    m.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
    pts = m.CreatePointsAttr()
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    for t in range(3):
        pts.Set(Vt.Vec3fArray.FromNumpy(P + t), Usd.TimeCode(2 * t))  # every other time code
    stage.GetRootLayer().Save()
    with pytest.raises(FormatError, match="faceVertexCounts"):
        load(path)  # the first mesh (/root/other) has no faces
    with pytest.warns(Warning, match="fan-triangulated"):
        seq = load(path, prim="/root/quad")
    np.testing.assert_array_equal(seq.faces, [[3, 2, 1], [3, 1, 0]])
    assert seq.n_frames == 3 and seq.fps == 5
    np.testing.assert_allclose(seq.vertices[1], P + 1 + [0, 2, 0])
    with pytest.warns(Warning):
        local = load(path, prim="/root/quad", local=True)
    np.testing.assert_allclose(local.vertices[1], P + 1)
    with pytest.raises(FormatError, match="expected a Mesh prim"):
        load(path, prim="/root")


def test_usd_malformed(tmp_path):
    pytest.importorskip("pxr")
    (tmp_path / "bad.usda").write_text("#usda 1.0\n(((( nonsense\n")
    with pytest.raises(FormatError, match=r"bad\.usda: could not open the USD stage"):
        load(tmp_path / "bad.usda")
    (tmp_path / "bad.usdc").write_bytes(b"PXR-USDC" + bytes(40))
    with pytest.raises(FormatError, match="could not open"):
        load(tmp_path / "bad.usdc")
    (tmp_path / "empty.usda").write_text("#usda 1.0\n")
    with pytest.raises(FormatError, match="Mesh prim, found none"):
        load(tmp_path / "empty.usda")


# -- glTF ----------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_gltf_round_trip_and_rules(tmp_path, ext):
    pytest.importorskip("pygltflib")
    seq = _seq(7)
    save(seq, tmp_path / f"a.{ext}")
    check_gltf_rules(tmp_path / f"a.{ext}")
    back = load(tmp_path / f"a.{ext}")
    np.testing.assert_array_equal(back.faces, seq.faces)
    np.testing.assert_array_equal(back.vertices[0], seq.vertices[0])
    np.testing.assert_allclose(back.vertices, seq.vertices, rtol=0, atol=GLTF_ATOL)
    assert back.fps == 24 and back.name == "grid"
    np.testing.assert_array_equal(back.groups["edge"], [0, 1, 2, 3])


def test_gltf_single_frame_has_no_targets(tmp_path):
    pytest.importorskip("pygltflib")
    seq = _seq(1)
    save(seq, tmp_path / "one.glb")
    doc = check_gltf_rules(tmp_path / "one.glb")
    assert "targets" not in doc["meshes"][0]["primitives"][0] and not doc.get("animations")
    np.testing.assert_array_equal(load(tmp_path / "one.glb").vertices, seq.vertices)


def test_gltf_malformed(tmp_path):
    pytest.importorskip("pygltflib")
    seq = _seq(3)
    save(seq, tmp_path / "ok.gltf")
    doc = json.loads((tmp_path / "ok.gltf").read_text())
    bad = json.loads(json.dumps(doc))
    bad["accessors"][0]["count"] = 10**6
    (tmp_path / "big.gltf").write_text(json.dumps(bad))
    with pytest.raises(FormatError, match="accessor 0: needs bytes"):
        load(tmp_path / "big.gltf")
    bad = json.loads(json.dumps(doc))
    bad["meshes"][0]["primitives"][0]["mode"] = 1
    (tmp_path / "lines.gltf").write_text(json.dumps(bad))
    with pytest.raises(FormatError, match="mode 4"):
        load(tmp_path / "lines.gltf")
    bad = json.loads(json.dumps(doc))
    bad["meshes"] = []
    (tmp_path / "nomesh.gltf").write_text(json.dumps(bad))
    with pytest.raises(FormatError, match="at least one mesh"):
        load(tmp_path / "nomesh.gltf")
    (tmp_path / "junk.glb").write_bytes(b"glTF\x02\0\0\0" + bytes(8))
    with pytest.raises(FormatError):
        load(tmp_path / "junk.glb")
    (tmp_path / "junk.gltf").write_text("{ not json")
    with pytest.raises(FormatError, match="could not parse"):
        load(tmp_path / "junk.gltf")


def _hand_made_gltf(path: Path, stride: bool = False):
    """A triangle with one sparse morph target (vertex 2 moves by (0, 0, 1)), keys at 0 and 0.5 s."""
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4")
    if stride:  # interleave a padding float after every position
        pos = np.concatenate([base, np.full((3, 1), 7, "<f4")], axis=1).tobytes()
    else:
        pos = base.tobytes()
    idx = np.array([0, 1, 2, 0], "<u2").tobytes()  # 3 indices + 2 bytes padding
    sp_i = np.array([2, 0], "<u2").tobytes()
    sp_v = np.array([0, 0, 1], "<f4").tobytes()
    times = np.array([0, 0.5], "<f4").tobytes()
    weights = np.array([0.0, 1.0], "<f4").tobytes()
    parts = [pos, idx, sp_i, sp_v, times, weights]
    offs = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).tolist()
    blob = b"".join(parts)
    views = [{"buffer": 0, "byteOffset": offs[k], "byteLength": len(parts[k])} for k in range(6)]
    if stride:
        views[0]["byteStride"] = 16
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"componentType": 5126, "count": 3, "type": "VEC3",
             "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123},
                        "values": {"bufferView": 3}}},
            {"bufferView": 4, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [0.5]},
            {"bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR"},
        ],
        "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "targets": [{"POSITION": 2}]}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "animations": [{"samplers": [{"input": 3, "output": 4, "interpolation": "LINEAR"}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
    }  # fmt: skip
    path.write_text(json.dumps(doc))
    return base


@pytest.mark.parametrize("stride", [False, True])
def test_gltf_hand_made_sparse_target_and_stride(tmp_path, stride):
    base = _hand_made_gltf(tmp_path / "h.gltf", stride=stride)
    seq = load(tmp_path / "h.gltf")
    assert seq.n_frames == 2 and seq.fps == 2 and seq.name == "tri"
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2]])
    np.testing.assert_array_equal(seq.vertices[0], base)
    np.testing.assert_array_equal(seq.vertices[1], base + [[0, 0, 0], [0, 0, 0], [0, 0, 1]])


@pytest.mark.slow
@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_khronos_validator_reports_nothing(tmp_path, ext):
    pytest.importorskip("pygltflib")
    pkg = validator_dir()
    save(_seq(5), tmp_path / f"v.{ext}")
    (tmp_path / "validate.js").write_text(VALIDATE_JS)
    out = subprocess.run(
        ["node", str(tmp_path / "validate.js"), str(pkg), str(tmp_path / f"v.{ext}")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    issues = json.loads(out.stdout)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    assert issues["numInfos"] == 0 and issues["numHints"] == 0, issues["messages"][:5]


# -- Alembic -------------------------------------------------------------------


def test_abc_round_trip_exact_for_float32(tmp_path):
    pytest.importorskip("alembic3d")
    seq = _seq(9)
    save(seq, tmp_path / "a.abc")
    back = load(tmp_path / "a.abc")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == 24 and back.name == "grid"
    np.testing.assert_array_equal(load(tmp_path / "a.abc", local=True).vertices, seq.vertices)


def test_abc_stores_clockwise_and_times_from_zero(tmp_path):
    a = pytest.importorskip("alembic3d")
    seq = _seq(3)
    save(seq, tmp_path / "w.abc")
    A, G = a.Abc, a.AbcGeom
    arc = A.IArchive(str(tmp_path / "w.abc"))
    obj = arc.getTop().getChild(0).getChild(0)
    sch = G.IPolyMesh(obj, A.WrapExistingFlag.kWrapExisting).getSchema()
    ts = sch.getTimeSampling()
    assert [ts.getSampleTime(k) for k in range(3)] == pytest.approx([0, 1 / 24, 2 / 24])
    idx = np.array(sch.getValue(A.ISampleSelector(ts.getSampleTime(0))).getFaceIndices())
    np.testing.assert_array_equal(idx.reshape(-1, 3), seq.faces[:, ::-1])


def _write_subd(path, translate):
    a = pytest.importorskip("alembic3d")
    import imath

    A, G, C = a.Abc, a.AbcGeom, a.AbcCoreAbstract
    arc = A.OArchive(str(path))
    tsi = arc.addTimeSampling(C.TimeSampling(0.5, 0.0))
    xf = G.OXform(arc.getTop(), "q")
    smp = G.XformSample()
    smp.setTranslation(imath.V3d(*translate))
    xf.getSchema().set(smp)
    sch = G.OSubD(xf, "qShape", tsi).getSchema()
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    ind = imath.IntArrayFromBuffer(np.array([3, 2, 1, 0], np.int32))  # clockwise quad
    cnt = imath.IntArrayFromBuffer(np.array([4], np.int32))
    for k in range(3):
        sch.set(G.OSubDSchemaSample(imath.V3fArrayFromBuffer(P + k), ind, cnt))
    return P


def test_abc_subd_under_a_translated_parent(tmp_path):
    P = _write_subd(tmp_path / "q.abc", (1, 2, 3))
    with pytest.warns(Warning, match="fan-triangulated"):
        world = load(tmp_path / "q.abc")
    with pytest.warns(Warning):
        local = load(tmp_path / "q.abc", local=True)
    assert world.n_frames == 3 and world.fps == 2 and world.name == "q"
    np.testing.assert_array_equal(world.faces, [[0, 1, 2], [0, 2, 3]])  # counter-clockwise
    np.testing.assert_array_equal(local.vertices[2], P + 2)
    np.testing.assert_array_equal(world.vertices[2], P + 2 + [1, 2, 3])


def test_abc_malformed(tmp_path):
    pytest.importorskip("alembic3d")
    (tmp_path / "bad.abc").write_bytes(b"Ogawa" + bytes(30))
    (tmp_path / "h5.abc").write_bytes(b"\x89HDF\r\n" + bytes(30))
    with pytest.raises(FormatError, match="HDF5 archive"):
        load(tmp_path / "h5.abc")
    with pytest.raises(FormatError, match=r"bad\.abc: expected an Alembic"):
        load(tmp_path / "bad.abc")
    save(_seq(2), tmp_path / "ok.abc")
    with pytest.raises(FormatError, match="prim '/nope'"):
        load(tmp_path / "ok.abc", prim="/nope")
    data = (tmp_path / "ok.abc").read_bytes()
    (tmp_path / "cut.abc").write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError):
        load(tmp_path / "cut.abc")


def test_scene_formats_refuse_huge_coordinates(tmp_path):
    seq = MeshSequence(np.array([[0, 0, 0], [1e300, 0, 0], [0, 1, 0]], float), [[0, 1, 2]])
    with pytest.raises(UsageError, match="float32"):
        save(seq, tmp_path / "h.pc2")
