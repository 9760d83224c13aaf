"""``meshseq example --subdivide`` streamed to disk, and ``convert`` / ``info`` with zarr stores."""

from __future__ import annotations

import json

import numpy as np
import pytest

import meshseq
from meshseq import datasets
from meshseq.datasets.streamed import open_example

pytest.importorskip("zarr")


def test_cli_example_subdivide_streams_to_zarr_and_pc2(cli, tmp_path):
    out = tmp_path / "big.zarr"
    res = cli("example", "walker", "--subdivide", "1", "--frames", "12", "-o", out)
    assert res.code == 0, res.err
    z = meshseq.load(out)
    ref = open_example("walker", subdivide=1, frames=12)
    assert (z.n_frames, z.n_vertices, z.name) == (12, 27090, "walker_sub1")
    assert np.array_equal(z.read(), ref.read().astype(np.float32))
    assert cli("example", "walker", "--subdivide", "1", "--frames", "12", "-o", out).code == 2  # exists
    res = cli("example", "twist_bar", "--subdivide", "1", "--frames", "3", "-o", tmp_path / "bar.pc2")
    assert res.code == 0, res.err
    assert meshseq.load(tmp_path / "bar.pc2").n_vertices == open_example("twist_bar", subdivide=1, frames=3).n_vertices
    res = cli("example", "walker", "--subdivide", "7", "-o", tmp_path / "x.zarr")
    assert res.code == 2 and "--subdivide" in res.err


def test_cli_convert_zarr_both_ways(cli, tmp_path):
    seq = datasets.load("twist_bar", frames=5)
    meshseq.save(seq, tmp_path / "bar.npz")
    assert cli("convert", tmp_path / "bar.npz", tmp_path / "bar.zarr").code == 0
    assert cli("convert", tmp_path / "bar.zarr", tmp_path / "bar.zarr", "--force").code == 2  # the input
    assert cli("convert", tmp_path / "bar.zarr", tmp_path / "back.mdd", "--frames", "1:4").code == 0
    back = meshseq.load(tmp_path / "back.mdd")
    assert np.array_equal(back.vertices, seq.vertices[1:4].astype(np.float32)) and back.start_frame == 1.0
    res = cli("info", tmp_path / "bar.zarr", "--json")
    assert res.code == 0 and '"frames": 5' in res.out


SPEC = {"version": 1, "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}},
        "keyframes": [{"frame": 6, "handles": {"head": {"translate": [0, 0.3, 0.1]}}}]}


@pytest.mark.slow
def test_cli_edit_stream_matches_the_in_memory_edit(cli, tmp_path):
    import warnings

    walker = datasets.load("walker", frames=36, resolution=0.5)
    meshseq.save(walker, tmp_path / "in.zarr", chunk_frames=8)
    (tmp_path / "spec.json").write_text(json.dumps(SPEC))
    with warnings.catch_warnings():
        warnings.simplefilter("error", meshseq.MeshWarning)  # the defaults are streamed: no warning
        res = cli("edit", tmp_path / "in.zarr", tmp_path / "spec.json", "-o", tmp_path / "s.zarr", "--stream",
                  "--report", tmp_path / "rep.json")
    assert res.code == 0, res.err
    assert "ETA" in res.err and "36/36 frames" in res.err
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["frames"] == 36 and rep["streamed_solver"] == {} and rep["handle_paths"] == "rotations"
    res = cli("edit", tmp_path / "in.zarr", tmp_path / "spec.json", "-o", tmp_path / "m.zarr")
    assert res.code == 0, res.err
    s_, m_ = meshseq.load(tmp_path / "s.zarr").read(), meshseq.load(tmp_path / "m.zarr").read()
    assert np.abs(s_.astype(float) - m_).max() <= 1e-6 * walker.diagonal  # float32 stores of the same frames
    assert np.abs(m_ - walker.vertices).max() > 1e-2 * walker.diagonal
    (tmp_path / "vol.json").write_text(json.dumps({**SPEC, "solver": {"volume": "offset"}}))
    with pytest.warns(meshseq.MeshWarning, match="volume = 'offset' is not streamed"):
        res = cli("edit", tmp_path / "in.zarr", tmp_path / "vol.json", "-o", tmp_path / "v.zarr", "--stream")
    assert res.code == 0, res.err


@pytest.mark.realdata
def test_cli_convert_alembic_to_zarr_real_data(cli, tmp_path):
    from shared_data import data_path

    abc = data_path("dembones_bone", "Bone_Anim.abc")
    res = cli("convert", abc, tmp_path / "bone.zarr")
    assert res.code == 0, res.err
    with pytest.warns(meshseq.MeshWarning):
        ref = meshseq.load(abc)
    z = meshseq.load(tmp_path / "bone.zarr")
    assert (z.n_frames, z.n_vertices) == (ref.n_frames, ref.n_vertices) and np.array_equal(z.faces, ref.faces)
    assert np.array_equal(z.read(), ref.vertices.astype(np.float32))  # Alembic's float32, bit for bit
