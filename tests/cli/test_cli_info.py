"""``meshseq info``: the facts it reports, as a table and as JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from clihelpers import run_subprocess, write_obj

import meshseq
from meshseq import MeshSequence


def _info(cli, *args):
    res = cli("info", *args, "--json")
    assert res.code == 0, res.err
    return json.loads(res.out)


def test_info_json_cube(cli, cube_npz):
    info = _info(cli, cube_npz)
    assert (info["frames"], info["vertices"], info["faces"]) == (4, 8, 12)
    assert info["fps"] == 12
    assert info["components"] == 1 and info["boundary_loops"] == 0 and info["closed"] is True
    assert info["degenerate_faces"] == 0 and info["isolated_vertices"] == 0
    assert info["connectivity"] == "constant"
    assert info["format"].startswith("npz")
    np.testing.assert_allclose(info["bbox"]["min"], [0, 0, 0])
    np.testing.assert_allclose(info["bbox"]["max"], [2.5, 1, 1])
    assert info["bbox"]["diagonal"] == pytest.approx(np.sqrt(2.5**2 + 2))


def test_info_reports_mesh_defects(cli, tmp_path):
    # two triangles (one boundary loop) + a separate degenerate triangle + an isolated vertex
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [7, 0, 0], [9, 9, 9]])
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    p = write_obj(tmp_path / "defects.obj", V, F)
    info = _info(cli, p)
    assert (info["frames"], info["vertices"], info["faces"]) == (1, 8, 3)
    assert info["components"] == 2
    assert info["boundary_loops"] == 2
    assert info["degenerate_faces"] == 1
    assert info["isolated_vertices"] == 1
    assert any("degenerate" in w for w in info["warnings"])


def test_info_degenerate_in_a_later_frame(cli, tmp_path):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    flat = V.copy()
    flat[2] = [0.5, 0, 0]
    seq = MeshSequence(np.stack([V, flat]), [[0, 1, 2]])
    p = tmp_path / "s.npz"
    meshseq.save(seq, p)
    info = _info(cli, p)
    assert info["degenerate_faces"] == 0 and info["degenerate_faces_any_frame"] == 1


def test_info_groups(cli, tmp_path):
    seq = MeshSequence(np.zeros((1, 4, 3)) + np.eye(4, 3), [[0, 1, 2], [0, 2, 3]], groups={"foot_l": [0, 1]})
    p = tmp_path / "g.npz"
    meshseq.save(seq, p)
    assert _info(cli, p)["groups"] == {"foot_l": 2}
    res = cli("info", p)
    assert "foot_l (2)" in res.out


def test_info_table(cli, cube_npz):
    res = cli("info", cube_npz)
    assert res.code == 0
    for key in ("frames", "vertices", "faces", "fps", "bbox diagonal", "components", "boundary loops",
                "degenerate faces", "connectivity"):
        assert key in res.out
    rows = {line.split()[0]: line.split()[1] for line in res.out.splitlines() if line.strip()}
    assert rows["frames"] == "4" and rows["vertices"] == "8" and rows["faces"] == "12"


def test_info_obj_folder_and_pattern(cli, tmp_path):
    from clihelpers import cube_sequence

    cube = cube_sequence(3)
    d = tmp_path / "frames"
    d.mkdir()
    for t in range(3):
        write_obj(d / f"frame_{t + 1}.obj", cube.vertices[t], cube.faces)
    info = _info(cli, d)
    assert (info["frames"], info["vertices"], info["faces"]) == (3, 8, 12)
    assert info["format"].startswith("obj-sequence")
    assert _info(cli, d / "frame_%d.obj")["frames"] == 3


def test_info_point_cache_with_faces_option(cli, tmp_path, cube_npz):
    res = cli("convert", cube_npz, tmp_path / "c.pc2")
    assert res.code == 0, res.err
    (tmp_path / "c.obj").rename(tmp_path / "topology.obj")
    res = cli("info", tmp_path / "c.pc2")
    assert res.code == 2 and "c.pc2" in res.err
    info = _info(cli, tmp_path / "c.pc2", "--faces", tmp_path / "topology.obj")
    assert (info["frames"], info["vertices"], info["faces"]) == (4, 8, 12)


@pytest.mark.slow
def test_info_subprocess(cube_npz):
    res = run_subprocess("info", cube_npz, "--json")
    assert res.code == 0 and res.err == ""
    assert json.loads(res.out)["faces"] == 12


def test_version(cli):
    res = cli("--version")
    assert res.code == 0 and res.out.strip() == f"meshseq {meshseq.__version__}"
