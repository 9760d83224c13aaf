"""Alembic and USD frame ranges read lazily (``meshseq.streaming.open_sequence``): the same frames as the eager
readers, reading only the samples asked for."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq
from meshseq.streaming import open_sequence
from shared_data import data_path


def _counting(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def wrapped(*a, **k):
        calls.append(a)
        return real(*a, **k)

    monkeypatch.setattr(module, name, wrapped)
    return calls


@pytest.mark.realdata
def test_alembic_frame_ranges_equal_the_eager_reader(monkeypatch):
    pytest.importorskip("alembic3d")
    from meshseq.io import alembic

    path = data_path("dembones_bone/Bone_Anim.abc")
    with pytest.warns(meshseq.MeshWarning):
        eager = meshseq.load(path)
    with pytest.warns(meshseq.MeshWarning):
        lazy = open_sequence(path)
    assert lazy.is_lazy and lazy.n_frames == eager.n_frames == 400
    assert np.array_equal(lazy.faces, eager.faces) and lazy.fps == eager.fps and lazy.start_frame == eager.start_frame
    calls = _counting(monkeypatch, alembic, "_sample")
    assert np.array_equal(lazy.read(100, 110), eager.vertices[100:110])
    assert len(calls) == 10  # those ten samples, nothing else
    assert np.array_equal(lazy[::50].read(), eager.vertices[::50])
    # local=True: the shape's own space (the archive's parent Xform adds about (0, 0.385, 0))
    with pytest.warns(meshseq.MeshWarning):
        local, local_eager = alembic.open_abc(path, local=True), alembic.read_abc(path, local=True)
    assert np.array_equal(local.read(7, 8), local_eager.vertices[7:8])
    assert np.allclose(lazy.read(7, 8) - local.read(7, 8), [0, 0.385, 0], atol=1e-3)


def test_usd_frame_ranges_equal_the_eager_reader(tmp_path, monkeypatch):
    pytest.importorskip("pxr")
    from meshseq.io import usd

    seq = meshseq.datasets.load("walker", frames=24, resolution=0.5)
    meshseq.save(seq, tmp_path / "w.usdc")
    eager = meshseq.load(tmp_path / "w.usdc")
    lazy = open_sequence(tmp_path / "w.usdc")
    assert lazy.is_lazy and lazy.n_frames == 24
    assert np.array_equal(lazy.faces, eager.faces) and lazy.fps == eager.fps and lazy.up == eager.up
    assert sorted(lazy.groups) == sorted(eager.groups)
    calls = _counting(monkeypatch, usd._Mesh, "points")
    assert np.array_equal(lazy.read(5, 9), eager.vertices[5:9])
    assert len(calls) == 4
    assert np.abs(lazy.read(5, 9) - seq.vertices[5:9]).max() < 1e-6 * seq.diagonal  # float32 points


@pytest.mark.realdata
def test_streamed_edit_reads_an_alembic_input_lazily(tmp_path):
    pytest.importorskip("alembic3d")
    pytest.importorskip("zarr")
    from meshseq.pipeline import edit
    from meshseq.spec.stream import stream_edit

    path = data_path("dembones_bone/Bone_Anim.abc")
    with pytest.warns(meshseq.MeshWarning):
        seq = meshseq.load(path)
    spec = {"version": 1, "handles": {"base": {"sphere": {"frame": 0, "center": seq.vertices[0, 0].tolist(), "radius": 0.05}},
                                      "tip": {"sphere": {"frame": 0, "center": seq.vertices[0, -1].tolist(), "radius": 0.05}}},
            "keyframes": [{"frame": 200, "handles": {"tip": {"translate": [0.0, 0.05, 0.0]}}}]}
    with pytest.warns(meshseq.MeshWarning):
        stream_edit(path, spec, tmp_path / "e.zarr", chunk_frames=50, writer_options={"float32": False})
    ref = edit(seq, spec)
    got = meshseq.load(tmp_path / "e.zarr").read()
    assert np.abs(got - ref.vertices).max() <= 1e-10 * seq.diagonal
    assert np.abs(ref.vertices - seq.vertices).max() > 1e-3 * seq.diagonal
