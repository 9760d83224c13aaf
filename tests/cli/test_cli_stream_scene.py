"""``meshseq edit --stream`` writing Alembic and USD outputs frame chunk by frame chunk (issue 13): the same
frames as the streamed edit into a zarr store."""

from __future__ import annotations

import json

import numpy as np
import pytest

import meshseq
from meshseq import datasets

from streamhelpers import SPEC

pytest.importorskip("zarr")


def test_cli_edit_stream_to_alembic_and_usd(cli, tmp_path):
    walker = datasets.load("walker", frames=36, resolution=0.5)
    meshseq.save(walker, tmp_path / "in.zarr", chunk_frames=8)
    (tmp_path / "spec.json").write_text(json.dumps(SPEC))
    res = cli("edit", tmp_path / "in.zarr", tmp_path / "spec.json", "-o", tmp_path / "s.zarr", "--stream",
              "--chunk-frames", "8")
    assert res.code == 0, res.err
    ref = meshseq.load(tmp_path / "s.zarr").read().astype(np.float64)  # float32 frames, as the others store them
    assert np.abs(ref - walker.vertices).max() > 1e-2 * walker.diagonal  # an edit happened
    outs = []
    if pytest.importorskip("alembic3d"):
        outs.append("e.abc")
    try:
        import pxr  # noqa: F401
        outs += ["e.usdc", "e.usda"]
    except ImportError:
        pass
    for name in outs:
        res = cli("edit", tmp_path / "in.zarr", tmp_path / "spec.json", "-o", tmp_path / name, "--stream",
                  "--chunk-frames", "8")
        assert res.code == 0, res.err
        got = meshseq.load(tmp_path / name)
        assert got.n_frames == 36 and np.array_equal(got.faces, walker.faces)
        assert np.array_equal(got.vertices, ref), name
    if "e.usdc" in outs:  # 36 frames in chunks of 8: five clip layers and the manifest beside the file
        assert len(list((tmp_path / "e.usdc.clips").iterdir())) == 6
