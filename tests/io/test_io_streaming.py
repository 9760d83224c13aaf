"""Frames on demand and appending writers: zarr stores, PC2/MDD memory maps, OBJ-sequence ranges."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
import warnings

import numpy as np
import pytest

import meshseq
from meshseq.errors import FormatError, UsageError
from meshseq.streaming import LazySequence, open_sequence, open_writer
from shared_data import data_path

zarr = pytest.importorskip("zarr")


@pytest.fixture(scope="module")
def walker():
    return meshseq.datasets.load("walker", frames=23)


def f32(a):
    return np.asarray(a, np.float32)


# -- zarr ------------------------------------------------------------------
def test_zarr_round_trip_float32_chunks_and_attributes(tmp_path, walker):
    seq = walker.replace(up="+Z", meters_per_unit=0.01, start_frame=7.0)
    meshseq.save(seq, tmp_path / "w.zarr", chunk_frames=5)
    z = meshseq.load(tmp_path / "w.zarr")
    assert isinstance(z, LazySequence) and z.dtype == np.float32
    assert (z.n_frames, z.n_vertices, z.n_faces, z.chunk_frames) == (23, seq.n_vertices, seq.n_faces, 5)
    assert (z.fps, z.up, z.meters_per_unit, z.start_frame, z.name) == (seq.fps, "+Z", 0.01, 7.0, "walker")
    assert np.array_equal(z.faces, seq.faces)
    assert sorted(z.groups) == sorted(seq.groups) and all(np.array_equal(z.groups[k], seq.groups[k]) for k in seq.groups)
    # the bytes as zarr itself reads them, independent of our reader: float32 of the input, one file per chunk
    raw = zarr.open_group(str(tmp_path / "w.zarr"), mode="r")["vertices"]
    assert raw.chunks == (5, seq.n_vertices, 3) and np.array_equal(raw[...], f32(seq.vertices))
    assert sorted(p.name for p in (tmp_path / "w.zarr" / "vertices" / "c").iterdir()) == ["0", "1", "2", "3", "4"]
    assert np.array_equal(z.read(4, 11), f32(seq.vertices[4:11]))  # crosses chunk borders
    assert np.array_equal(z.frame(-1), f32(seq.vertices[-1]))
    assert np.array_equal(z[3:20:4].read(), f32(seq.vertices[3:20:4]))
    assert z[3:20:4].start_frame == 10.0
    assert np.abs(z.vertices - seq.vertices).max() < 1e-6 * seq.diagonal
    s, e = z.summary(), seq.summary()
    for k in ("frames", "vertices", "faces", "components", "boundary_loops", "groups", "degenerate_faces"):
        assert s[k] == e[k], k
    assert np.allclose(s["bbox"]["min"], e["bbox"]["min"], atol=1e-6)


def test_zarr_float64_is_exact_and_uvs_kept(tmp_path, walker):
    uvs = np.random.default_rng(3).random((walker.n_faces, 3, 2))
    seq = walker.replace(uvs=uvs)
    meshseq.save(seq, tmp_path / "w.zarr", float32=False)
    z = meshseq.load(tmp_path / "w.zarr")
    assert z.dtype == np.float64 and np.array_equal(z.vertices, seq.vertices) and np.array_equal(z.uvs, uvs)


def test_zarr_reads_only_the_chunks_asked_for(tmp_path, walker):
    meshseq.save(walker, tmp_path / "w.zarr", chunk_frames=4)
    shutil.rmtree(tmp_path / "w.zarr" / "vertices" / "c" / "5")  # frames 20..22 are gone
    z = meshseq.load(tmp_path / "w.zarr")
    assert np.array_equal(z.read(0, 20), f32(walker.vertices[:20]))  # never touches chunk 5


def test_zarr_writer_appends_uneven_chunks_and_commits_whole_chunks(tmp_path, walker):
    path = tmp_path / "w.zarr"
    w = open_writer(path, walker, walker.n_frames, chunk_frames=6)
    sizes = [1, 4, 2, 9, 7]  # not aligned with the chunks of 6
    committed = []
    a = 0
    for k in sizes:
        w.append(walker.vertices[a : a + k])
        a += k
        committed.append(w.frames_committed)
        # a reader of the store under construction sees the committed frames, whole chunks only
        meta = dict(zarr.open_group(str(w.tmp), mode="r").attrs)["meshseq"]
        assert meta["frames"] == w.frames_committed
        assert not path.exists()
    assert committed == [0, 0, 6, 12, 23]
    w.close()
    assert np.array_equal(meshseq.load(path).read(), f32(walker.vertices))
    with pytest.raises(UsageError, match="output exists"):
        open_writer(path, walker, 3, overwrite=False)


def test_zarr_writer_refuses_a_wrong_count_and_leaves_no_output(tmp_path, walker):
    path = tmp_path / "w.zarr"
    with pytest.raises(UsageError, match="5 frames written, 23 announced"):
        with open_writer(path, walker, walker.n_frames) as w:
            w.append(walker.vertices[:5])
    assert not path.exists() and list(tmp_path.iterdir()) == []
    with pytest.raises(UsageError, match="more than the 2 frames"):
        with open_writer(path, walker, 2) as w:
            w.append(walker.vertices[:3])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_zarr_killed_writer_leaves_no_output_and_an_earlier_store_intact(tmp_path, walker):
    path = tmp_path / "w.zarr"
    meshseq.save(walker[:3], path)
    code = f"""
import os, numpy as np, meshseq
from meshseq.streaming import open_writer
seq = meshseq.datasets.load("walker", frames=23)
w = open_writer({str(path)!r}, seq, 23, chunk_frames=4)
w.append(seq.vertices[:9])
os._exit(9)   # killed between chunks: no close
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 9, r.stderr
    assert meshseq.load(path).n_frames == 3  # the earlier store, untouched
    (left,) = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    meta = dict(zarr.open_group(str(left), mode="r").attrs)["meshseq"]
    assert meta["frames"] == 8  # two whole chunks committed; the ninth frame was still buffered
    with pytest.raises(FormatError, match="incomplete store: 8 of 23"):
        meshseq.load(left.rename(tmp_path / "left.zarr"))


def test_zarr_bad_stores_are_refused(tmp_path, walker):
    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(FormatError, match="empty.zarr"):
        meshseq.load(tmp_path / "empty.zarr")
    with pytest.raises(FormatError, match="no such zarr store"):
        meshseq.load(tmp_path / "missing.zarr")
    g = zarr.open_group(str(tmp_path / "other.zarr"), mode="w")
    g.attrs["x"] = 1
    with pytest.raises(FormatError, match="expected a meshseq store"):
        meshseq.load(tmp_path / "other.zarr")
    V = walker.vertices[:4].copy()
    V[2, 5, 1] = np.nan
    with pytest.raises(UsageError, match="NaN"):
        with open_writer(tmp_path / "nan.zarr", walker, 4) as w:
            w.append(V)
    assert not (tmp_path / "nan.zarr").exists() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


# -- point caches and OBJ sequences --------------------------------------------
def _pc2_by_hand(path):
    data = path.read_bytes()
    _, _, n, _, _, T = struct.unpack_from("<12siiffi", data)
    return np.frombuffer(data, "<f4", offset=32).reshape(T, n, 3)


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_point_cache_open_reads_ranges_and_appending_writer_matches_save(tmp_path, walker, ext):
    eager = tmp_path / f"eager.{ext}"
    meshseq.save(walker, eager)
    lazy = open_sequence(eager)
    assert isinstance(lazy, LazySequence) and lazy.dtype == np.float32
    ref = meshseq.load(eager)
    assert (lazy.fps, lazy.start_frame, lazy.up) == (ref.fps, ref.start_frame, ref.up)
    assert np.array_equal(lazy.read(5, 17), f32(ref.vertices[5:17]))
    assert np.array_equal(lazy.faces, ref.faces)
    streamed = tmp_path / f"streamed.{ext}"
    with open_writer(streamed, walker, walker.n_frames) as w:
        for a in range(0, walker.n_frames, 7):
            w.append(walker.vertices[a : a + 7])
    assert streamed.read_bytes() == eager.read_bytes()
    assert streamed.with_suffix(".obj").is_file()
    if ext == "pc2":
        assert np.array_equal(_pc2_by_hand(streamed), f32(walker.vertices))
        assert json.loads((tmp_path / "streamed.pc2.json").read_text())["fps"] == walker.fps
    # a lazy sequence saved to a cache goes through the appending writer: same bytes
    meshseq.save(lazy, tmp_path / f"again.{ext}")
    assert (tmp_path / f"again.{ext}").read_bytes() == eager.read_bytes()


def test_point_cache_writer_killed_leaves_nothing(tmp_path, walker):
    with pytest.raises(RuntimeError):
        with open_writer(tmp_path / "x.pc2", walker, walker.n_frames) as w:
            w.append(walker.vertices[:4])
            raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


def test_truncated_pc2_is_refused_without_reading_frames(tmp_path, walker):
    meshseq.save(walker, tmp_path / "x.pc2")
    data = (tmp_path / "x.pc2").read_bytes()
    (tmp_path / "x.pc2").write_bytes(data[:-12])
    with pytest.raises(FormatError, match="truncated"):
        open_sequence(tmp_path / "x.pc2")


def test_obj_sequence_range_reads_only_its_files(tmp_path, walker):
    seq = walker[:9]
    meshseq.save(seq, tmp_path / "objs")
    lazy = open_sequence(tmp_path / "objs")
    assert lazy.n_frames == 9 and lazy.dtype == np.float64
    (tmp_path / "objs" / "frame_0007.obj").write_text("garbage that is not an OBJ\n")
    assert np.array_equal(lazy.read(2, 6), seq.vertices[2:6])  # frame 7 is never opened
    with pytest.raises(FormatError, match="frame_0007"):
        lazy.read(6, 9)
    assert sorted(lazy.groups) == sorted(seq.groups)


@pytest.mark.slow
def test_obj_sequence_writer_folder_and_pattern(tmp_path, walker):
    seq = walker[:6]
    for out in (tmp_path / "folder", tmp_path / "pat" / "f_%03d.obj"):
        with open_writer(out, seq, 6) as w:
            w.append(seq.vertices[:2])
            w.append(seq.vertices[2:])
        back = meshseq.load(out)
        assert np.array_equal(back.vertices, seq.vertices) and np.array_equal(back.faces, seq.faces)
    assert sorted(p.name for p in (tmp_path / "pat").iterdir())[0] == "f_000.obj"
    with pytest.raises(RuntimeError):
        with open_writer(tmp_path / "never", seq, 6) as w:
            w.append(seq.vertices[:2])
            raise RuntimeError("stop")
    assert not (tmp_path / "never").exists()


def test_lazy_to_other_formats_materializes(tmp_path, walker):
    meshseq.save(walker[:4], tmp_path / "w.zarr")
    z = meshseq.load(tmp_path / "w.zarr")
    meshseq.save(z, tmp_path / "w.npz")
    assert np.array_equal(meshseq.load(tmp_path / "w.npz").vertices, f32(walker.vertices[:4]).astype(np.float64))


# -- real data -------------------------------------------------------------------
@pytest.mark.realdata
def test_crane_pc2_lazy_matches_eager_and_zarr_round_trip(tmp_path):
    pc2 = data_path("crane", "crane.pc2")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        eager = meshseq.load(pc2)
        lazy = open_sequence(pc2)
    assert np.array_equal(lazy.read(), f32(eager.vertices)) and np.array_equal(lazy.read(), _pc2_by_hand(pc2))
    meshseq.save(lazy, tmp_path / "crane.zarr", chunk_frames=16)
    z = meshseq.load(tmp_path / "crane.zarr")
    assert np.array_equal(z.read(), _pc2_by_hand(pc2))  # float32 kept bit for bit through zarr


def test_lazy_summary_reports_the_same_topology_as_the_eager_one(tmp_path):
    """A zarr (lazy) sequence and the same sequence in memory agree on every summary fact, including
    the ones that need more than boundary loops: a doubled face is a duplicate and a non-manifold
    fin makes the mesh not closed (a lazy summary once called this mesh "closed")."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [2, 2, 2]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 2, 4], [1, 2, 4]])  # tetra + doubled fin
    seq = meshseq.MeshSequence(np.stack([V, V * 1.5]), F, groups={"a": [0, 1]})
    meshseq.save(seq, tmp_path / "s.zarr")
    lazy = meshseq.load(tmp_path / "s.zarr")
    eager = seq.summary()
    got = lazy.summary()
    assert got.pop("stored_dtype") == "float32"
    got.pop("name"), eager.pop("name")  # the store names the sequence after its file
    assert got == eager
    # independent counts: edge (1,2) has four faces, the fin's other edges two each, vertex 5 is isolated
    assert eager["non_manifold_edges"] == 1 and eager["duplicate_faces"] == 1 and eager["closed"] is False
    assert eager["isolated_vertices"] == 1
