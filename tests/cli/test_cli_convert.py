"""``meshseq convert``: formats, frame ranges, fps, --force and never writing the input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from clihelpers import cube_sequence, snapshot

import meshseq


@pytest.mark.parametrize("target, opts", [("out.pc2", []), ("out.mdd", []), ("out.npz", ["-o"]),
                                          ("seq/frame_%03d.obj", []), ("seqdir/", []), ("seqdir/", ["-o"]),
                                          ("seqdir", ["--format", "folder", "-o"])])
def test_convert_round_trip(cli, cube_npz, tmp_path, target, opts):
    out = tmp_path / target
    res = cli("convert", cube_npz, *opts, str(out) + ("/" if target.endswith("/") else ""))
    assert res.code == 0, res.err
    back = meshseq.load(out if "%" not in target else str(out))
    src = cube_sequence()
    assert back.n_frames == src.n_frames and back.n_vertices == 8
    np.testing.assert_array_equal(back.faces, src.faces)
    np.testing.assert_allclose(back.vertices, src.vertices, atol=1e-6)


def test_convert_single_obj_needs_one_frame(cli, cube_npz, tmp_path):
    res = cli("convert", cube_npz, tmp_path / "one.obj")
    assert res.code == 2 and len(res.err_lines) == 1 and "one.obj" in res.err
    assert not (tmp_path / "one.obj").exists()
    res = cli("convert", cube_npz, tmp_path / "one.obj", "--frames", "2")
    assert res.code == 0, res.err
    np.testing.assert_allclose(meshseq.load(tmp_path / "one.obj").vertices[0], cube_sequence().vertices[2])


def test_convert_frames_and_fps(cli, cube_npz, tmp_path):
    out = tmp_path / "part.npz"
    res = cli("convert", cube_npz, out, "--frames", "1:3", "--fps", "48")
    assert res.code == 0, res.err
    back = meshseq.load(out)
    assert back.n_frames == 2 and back.fps == 48
    np.testing.assert_allclose(back.vertices, cube_sequence().vertices[1:3])


def test_existing_output_needs_force(cli, cube_npz, tmp_path):
    out = tmp_path / "o.npz"
    out.write_bytes(b"precious")
    res = cli("convert", cube_npz, out)
    assert res.code == 2 and len(res.err_lines) == 1 and "--force" in res.err and "o.npz" in res.err
    assert out.read_bytes() == b"precious"
    res = cli("convert", cube_npz, out, "--force")
    assert res.code == 0, res.err
    assert meshseq.load(out).n_frames == 4


def test_never_writes_the_input(cli, cube_npz):
    before = snapshot(cube_npz.parent)
    for extra in ([], ["--force"]):
        res = cli("convert", cube_npz, cube_npz, *extra)
        assert res.code == 2 and "input" in res.err and len(res.err_lines) == 1
    assert snapshot(cube_npz.parent) == before


def test_bad_fps_and_frames(cli, cube_npz, tmp_path):
    res = cli("convert", cube_npz, tmp_path / "o.npz", "--fps", "0")
    assert res.code == 2 and "--fps" in res.err
    res = cli("convert", cube_npz, tmp_path / "o.npz", "--frames", "9:12")
    assert res.code == 2 and "frames" in res.err
    assert not (tmp_path / "o.npz").exists()


def test_convert_pc2_to_mdd_keeps_float32_and_fps_exactly(cli, cube_npz, tmp_path):
    assert cli("convert", cube_npz, tmp_path / "a.pc2").code == 0
    assert json.loads((tmp_path / "a.pc2.json").read_text())["fps"] == 12    # PC2 keeps fps in a sidecar
    assert cli("convert", tmp_path / "a.pc2", tmp_path / "b.mdd").code == 0
    a = meshseq.load(tmp_path / "a.pc2")
    b = meshseq.load(tmp_path / "b.mdd", faces=tmp_path / "a.obj")
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.vertices, cube_sequence().vertices.astype(np.float32))
    assert a.fps == b.fps == 12                                             # MDD keeps it in its frame times


@pytest.fixture
def obj_folder(tmp_path):
    from clihelpers import write_obj

    d = tmp_path / "frames"
    d.mkdir()
    cube = cube_sequence(4)
    for t in range(4):
        write_obj(d / f"f_{t:04d}.obj", cube.vertices[t], cube.faces)
    return d


@pytest.mark.parametrize(
    "inp,out",
    [
        ("frames", "frames"),                       # the folder itself
        ("frames/*.obj", "frames"),                 # a glob's folder would be replaced
        ("frames", "frames/f_%04d.obj"),            # the same file names
        ("frames/f_%04d.obj", "frames/f_%04d.obj"),
        ("frames", "frames/g_%04d.obj"),            # new files inside the folder being read
    ],
)
def test_obj_sequence_output_never_touches_the_input(cli, obj_folder, tmp_path, monkeypatch, inp, out):
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    res = cli("convert", inp, out, "--force", "--frames", "0:2")
    assert res.code == 2 and len(res.err_lines) == 1 and "input" in res.err, res.err
    assert snapshot(tmp_path) == before


def test_sequence_folder_output_holding_the_input(cli, cube_npz):
    before = snapshot(cube_npz.parent)
    res = cli("convert", cube_npz, cube_npz.parent, "--force")
    assert res.code == 2 and "input" in res.err
    assert snapshot(cube_npz.parent) == before


def test_pattern_output_exists_says_force(cli, cube_npz, tmp_path):
    out = tmp_path / "o" / "k_%02d.obj"
    assert cli("convert", cube_npz, out).code == 0
    before = snapshot(tmp_path / "o")
    res = cli("convert", cube_npz, out)
    assert res.code == 2 and "--force" in res.err and "overwrite=True" not in res.err
    assert snapshot(tmp_path / "o") == before
    assert cli("convert", cube_npz, out, "--force").code == 0


def test_point_cache_output_never_writes_the_faces_input(cli, cube_npz, tmp_path):
    # c.pc2 reads its faces from c.obj; writing c.mdd -> also c.obj beside it?  Not over an input.
    assert cli("convert", cube_npz, tmp_path / "c.pc2").code == 0
    before = snapshot(tmp_path)
    res = cli("convert", tmp_path / "c.pc2", tmp_path / "c.obj", "--frames", "0", "--force")
    assert res.code == 2 and "input" in res.err
    assert snapshot(tmp_path) == before


def test_point_cache_companion_obj_needs_force(cli, cube_npz, tmp_path):
    # o.pc2 does not exist yet, but the o.obj it writes beside it does (with other faces)
    (tmp_path / "o.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    before = snapshot(tmp_path)
    res = cli("convert", cube_npz, tmp_path / "o.pc2")
    assert res.code == 2 and len(res.err_lines) == 1 and "o.obj" in res.err, res.err
    assert "--force" in res.err and "overwrite=True" not in res.err
    assert snapshot(tmp_path) == before
    assert cli("convert", cube_npz, tmp_path / "o.pc2", "--force").code == 0
    assert meshseq.load(tmp_path / "o.pc2").n_faces == 12
