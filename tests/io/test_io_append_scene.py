"""Appending Alembic (and USD) writers (issue 13): frames written as they come, read back by our readers to the
float32 of the frames given, and the bytes a whole-sequence save gives."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq
from meshseq.core.axes import to_y_up
from meshseq.errors import UsageError
from meshseq.io import alembic
from meshseq.streaming import as_frames, open_writer, stream_copy


def _seq(up="+Y", uvs=True):
    rng = np.random.default_rng(5)
    V0 = rng.normal(size=(30, 3))
    F = np.array([[i, (i + 1) % 30, (i + 7) % 30] for i in range(30)], np.int64)
    Vs = V0[None] + 0.1 * np.arange(11)[:, None, None] * rng.normal(size=(1, 30, 3))
    uv = rng.random((30, 3, 2)) if uvs else None
    return meshseq.MeshSequence(Vs, F, fps=24.0, name="blob", up=up, start_frame=3, uvs=uv)


@pytest.mark.parametrize("up", ["+Y", "+Z"])
def test_alembic_writer_reads_back_and_equals_save(tmp_path, up):
    pytest.importorskip("alembic3d")
    seq = _seq(up)
    with open_writer(tmp_path / "a.abc", seq, seq.n_frames) as w:
        assert isinstance(w, alembic.AbcWriter)
        for a in range(0, seq.n_frames, 4):  # chunks of 4: 4, 4, 3
            w.append(seq.vertices[a : a + 4])
    meshseq.save(seq, tmp_path / "b.abc")
    assert (tmp_path / "a.abc").read_bytes() == (tmp_path / "b.abc").read_bytes()
    back = meshseq.load(tmp_path / "a.abc")
    lazy = alembic.open_abc(tmp_path / "a.abc")
    R = to_y_up(up).astype(np.float32)  # Alembic is Y up
    want = seq.vertices.astype(np.float32) @ R.T
    assert back.n_frames == 11 and back.fps == 24.0 and back.start_frame == 3
    assert np.array_equal(back.vertices, want.astype(np.float64))
    assert np.array_equal(np.asarray(lazy.read(5, 9), np.float64), want[5:9].astype(np.float64))
    assert np.array_equal(back.faces, seq.faces)
    assert np.array_equal(back.uvs, seq.uvs.astype(np.float32).astype(np.float64))


def test_alembic_stream_copy_of_a_lazy_sequence(tmp_path):
    """meshseq.save of a lazy sequence to .abc goes through the appending writer, chunk by chunk."""
    pytest.importorskip("alembic3d")
    pytest.importorskip("zarr")
    seq = _seq(uvs=False)
    meshseq.save(seq, tmp_path / "s.zarr", chunk_frames=3)
    lazy = meshseq.load(tmp_path / "s.zarr")
    seen = []
    real = lazy.source.read

    def spy(a, b):
        seen.append(b - a)
        return real(a, b)

    lazy.source.read = spy
    meshseq.save(lazy, tmp_path / "l.abc")
    assert max(seen) <= 3  # never the whole sequence
    assert np.array_equal(meshseq.load(tmp_path / "l.abc").vertices, seq.vertices.astype(np.float32).astype(np.float64))


def test_alembic_writer_count_and_abort(tmp_path):
    pytest.importorskip("alembic3d")
    seq = _seq()
    w = open_writer(tmp_path / "c.abc", seq, seq.n_frames)
    w.append(seq.vertices[:5])
    with pytest.raises(UsageError, match="5 frames written, 11 announced"):
        w.close()
    assert not (tmp_path / "c.abc").exists() and list(tmp_path.iterdir()) == []
    with pytest.raises(UsageError, match="NaN"):
        with open_writer(tmp_path / "d.abc", seq, seq.n_frames) as w:
            w.append(np.full((1, 30, 3), np.nan))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("ext", [".usd", ".usda"])
def test_usd_writer_clips_read_back_as_save(tmp_path, ext):
    pytest.importorskip("pxr")
    from meshseq.io import usd

    seq = _seq("+Z")
    seq = seq.replace(groups={"left": np.arange(10)})
    path = tmp_path / f"a{ext}"
    with open_writer(path, seq, seq.n_frames) as w:
        assert isinstance(w, usd.UsdWriter)
        for a in range(0, seq.n_frames, 4):
            w.append(seq.vertices[a : a + 4])
    clips = sorted(p.name for p in usd.clips_folder(path).iterdir())
    assert clips == ["a.00000.usdc", "a.00001.usdc", "a.00002.usdc", "a.manifest.usda"]  # one layer per chunk
    meshseq.save(seq, tmp_path / f"b{ext}")
    a, b = meshseq.load(path), meshseq.load(tmp_path / f"b{ext}")
    assert np.array_equal(a.vertices, seq.vertices.astype(np.float32).astype(np.float64))
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert (a.fps, a.start_frame, a.up, a.name) == (b.fps, b.start_frame, b.up, b.name) == (24.0, 3, "+Z", "blob")
    assert np.array_equal(a.uvs, b.uvs) and set(a.groups) == {"left"} and np.array_equal(a.groups["left"], np.arange(10))
    lazy = usd.open_usd(path)
    assert lazy.n_frames == 11 and np.array_equal(lazy.read(6, 10), a.vertices[6:10])


def test_usd_writer_abort_leaves_nothing(tmp_path):
    pytest.importorskip("pxr")
    seq = _seq()
    w = open_writer(tmp_path / "c.usd", seq, seq.n_frames)
    w.append(seq.vertices[:5])
    with pytest.raises(UsageError, match="5 frames written, 11 announced"):
        w.close()
    assert list(tmp_path.iterdir()) == []
