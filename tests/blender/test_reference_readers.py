"""Files meshseq writes, read by Blender's own readers (USD, Alembic and glTF importers, Mesh Cache for PC2/MDD).

One Blender process (``drive_readers.py``) imports every file; the checks compare what Blender
evaluates at each frame with the sequence that was written: positions in world space (units and up
axis applied by Blender), UVs per corner, frame range and fps.  The sequence is the first frames of
the elastic cow (float32, as on disk) with synthetic UVs, starting at frame 5.
"""

from __future__ import annotations

import numpy as np
import pytest

import meshseq

from blenderhelpers import ROOT, run_blender

from shared_data import data_path

#: Blender's positions vs ours: float32 storage of cow-sized (~1) coordinates, then Blender's float32 matrix
READER_ATOL = 1e-6
FRAMES, START, FPS = 6, 5, 25.0
#: Blender turns a Y-up file Z up: (x, y, z) -> (x, -z, y)
Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def _cow() -> meshseq.MeshSequence:
    cow = meshseq.load(data_path("elastic_cow", "elastic_cow.mdd"))[:FRAMES]
    rng = np.random.default_rng(7)
    uv = rng.random((cow.n_faces, 3, 2)).astype(np.float32).astype(np.float64)
    return cow.replace(uvs=uv, start_frame=START, fps=FPS, up="+Z", name="cow")


#: every case is the elastic cow from ../shared/data, written in each format
pytestmark = pytest.mark.realdata

CASES = {  # name: (extension, sequence changes, world positions Blender should show from V)
    "usd_y_metres": (".usdc", {"up": "+Y"}, lambda V: V @ Y_TO_Z.T),
    "usd_z_centimetres": (".usda", {"up": "+Z", "meters_per_unit": 0.01}, lambda V: V * 0.01),
    "abc_z_up": (".abc", {"up": "+Z"}, lambda V: V),
    "glb_z_up": (".glb", {"up": "+Z", "uvs": None}, lambda V: V),  # per-corner UVs do not fit glTF
    "pc2": (".pc2", {}, lambda V: V),
    "mdd": (".mdd", {}, lambda V: V),
}


@pytest.fixture(scope="module")
def read_back(blender_python, tmp_path_factory):
    out = tmp_path_factory.mktemp("blender_readers")
    cow = _cow()
    files, seqs = [], {}
    for name, (ext, changes, _) in CASES.items():
        seq = cow.replace(**changes)
        path = out / f"{name}{ext}"
        meshseq.save(seq, path)
        seqs[name] = seq
        kind = ext.lstrip(".")[:3]
        files.append({"name": name, "path": str(path), "kind": kind, "obj": str(path.with_suffix(".obj")),
                      "fps": FPS, "frames": list(range(START, START + FRAMES)) if kind in ("usd", "abc", "glb") else list(range(FRAMES))})
    run_blender(blender_python, "drive_readers.py", {"out": str(out), "files": files}, out)
    return {n: dict(np.load(out / f"{n}.npz")) for n in CASES}, seqs


@pytest.mark.parametrize("name", list(CASES))
def test_blender_reads_our_positions_units_and_up_axis(read_back, name):
    got, seqs = read_back
    want = CASES[name][2](seqs[name].vertices)
    err = np.abs(got[name]["world"] - want).max()
    print(f"{name}: Blender world positions vs expected: max |dx| = {err:.3g}")
    assert err <= READER_ATOL * max(1.0, np.abs(want).max())


@pytest.mark.parametrize("name", ["usd_y_metres", "usd_z_centimetres", "abc_z_up"])
def test_blender_reads_our_uvs_per_corner(read_back, name):
    got, seqs = read_back
    seq = seqs[name]
    np.testing.assert_array_equal(got[name]["tris"], seq.faces)
    np.testing.assert_allclose(got[name]["uvs"], seq.uvs, atol=1e-7)


def test_usd_frame_range_and_fps_reach_blenders_scene(read_back):
    got, _ = read_back
    assert got["usd_y_metres"]["scene_fps"] == FPS
    assert got["usd_y_metres"]["scene_range"].tolist() == [START, START + FRAMES - 1]
