"""PC2 and MDD point caches: layout, bit-exact float32 round trips, faces from beside, malformed files."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from iohelpers import as_float32, grid_sequence

from meshseq import FormatError, UsageError
from meshseq.io import load, save


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_round_trip_bit_exact(tmp_path, ext):
    seq = as_float32(grid_sequence(7, fps=25))
    written = save(seq, tmp_path / f"c.{ext}")
    assert tmp_path / "c.obj" in written
    back = load(tmp_path / f"c.{ext}")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == 25 and back.name == "c"


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_float64_input_rounds_to_float32(tmp_path, ext):
    seq = grid_sequence(3)
    save(seq, tmp_path / f"c.{ext}")
    back = load(tmp_path / f"c.{ext}")
    np.testing.assert_array_equal(back.vertices, seq.vertices.astype(np.float32))


def test_pc2_layout_is_what_blender_reads(tmp_path):
    seq = as_float32(grid_sequence(4))
    save(seq, tmp_path / "b.pc2", write_obj=False, sidecar=False)
    assert not (tmp_path / "b.obj").exists() and not (tmp_path / "b.pc2.json").exists()
    data = (tmp_path / "b.pc2").read_bytes()
    magic, version, points, start, rate, samples = struct.unpack_from("<12siiffi", data)
    assert (magic, version, points, start, rate, samples) == (b"POINTCACHE2\0", 1, seq.n_vertices, 0.0, 1.0, 4)
    frames = np.frombuffer(data, "<f4", offset=32).reshape(4, seq.n_vertices, 3)
    np.testing.assert_array_equal(frames[2], seq.vertices[2])  # frame k of the cache = frame k


def test_mdd_layout_and_fps_from_times(tmp_path):
    seq = as_float32(grid_sequence(5, fps=12))
    save(seq, tmp_path / "m.mdd")
    data = (tmp_path / "m.mdd").read_bytes()
    frames, points = struct.unpack_from(">ii", data)
    times = np.frombuffer(data, ">f4", count=frames, offset=8)
    assert (frames, points) == (5, seq.n_vertices)
    np.testing.assert_allclose(times, np.arange(5) / 12, rtol=1e-7)
    assert load(tmp_path / "m.mdd").fps == 12
    assert load(tmp_path / "m.mdd", fps=50).fps == 50


def test_pc2_fps_default_sidecar_and_override(tmp_path):
    seq = as_float32(grid_sequence(3, fps=24))
    save(seq, tmp_path / "s.pc2", sidecar=False)
    assert load(tmp_path / "s.pc2").fps == 30
    save(seq, tmp_path / "s.pc2")
    assert json.loads((tmp_path / "s.pc2.json").read_text()) == {"fps": 24.0, "up": "+Y"}
    assert load(tmp_path / "s.pc2").fps == 24
    assert load(tmp_path / "s.pc2", fps=10).fps == 10
    save(seq.replace(fps=12), tmp_path / "s.pc2", sidecar=False)
    assert not (tmp_path / "s.pc2.json").exists() and load(tmp_path / "s.pc2").fps == 30
    (tmp_path / "s.pc2.json").write_text('{"fps": -1}')
    with pytest.raises(FormatError, match=r"s\.pc2\.json"):
        load(tmp_path / "s.pc2")


def test_faces_from_argument(tmp_path):
    seq = as_float32(grid_sequence(3))
    save(seq, tmp_path / "a.pc2", write_obj=False)
    with pytest.raises(FormatError, match=r"a\.pc2: no faces: expected a\.obj beside it, or pass faces="):
        load(tmp_path / "a.pc2")
    for faces in [seq.faces, seq, seq.faces.astype(np.int32)]:
        np.testing.assert_array_equal(load(tmp_path / "a.pc2", faces=faces).faces, seq.faces)
    save(seq[0], tmp_path / "topo.obj")
    np.testing.assert_array_equal(load(tmp_path / "a.pc2", faces=tmp_path / "topo.obj").faces, seq.faces)
    with pytest.raises(UsageError, match="faces"):
        load(tmp_path / "a.pc2", faces=np.zeros((3, 4), int))


def test_point_count_must_match_the_obj(tmp_path):
    seq = as_float32(grid_sequence(3))
    other = grid_sequence(1, nx=5)
    save(seq, tmp_path / "a.mdd", write_obj=False)
    save(other, tmp_path / "a.obj")
    with pytest.raises(FormatError, match=rf"a\.mdd: {seq.n_vertices} points per frame but .*a\.obj has {other.n_vertices} vertices"):
        load(tmp_path / "a.mdd")
    with pytest.raises(FormatError, match="points per frame"):
        load(tmp_path / "a.mdd", faces=other)
    with pytest.raises(FormatError, match="out of range"):
        load(tmp_path / "a.mdd", faces=other.faces)


def _pc2(points=3, samples=2, magic=b"POINTCACHE2\0", version=1, extra=0):
    body = np.zeros(points * samples * 3 + extra, "<f4").tobytes() if points > 0 and samples > 0 else b""
    return struct.pack("<12siiffi", magic, version, points, 0.0, 1.0, samples) + body


def _mdd(frames=2, points=3, extra=0):
    n = max(frames, 0) * (1 + 3 * max(points, 0)) + extra
    return struct.pack(">ii", frames, points) + np.zeros(max(n, 0), ">f4").tobytes()


@pytest.mark.parametrize(
    "data, match",
    [
        (b"POINTCACHE2", "header needs 32 bytes, file has 11"),
        (_pc2(magic=b"POINTCACHE3\0"), "magic"),
        (_pc2(version=2), "version 1, got 2"),
        (_pc2(points=0), "positive counts"),
        (_pc2(samples=-4), "positive counts"),
        (_pc2()[:-5], r"2 samples x 3 points = 104 bytes, file has 99 \(truncated\)"),
        (_pc2(extra=1), "file has 108"),
        (_pc2(points=3, samples=2)[:32] + b"\0" * 12, "truncated"),
    ],
)
def test_malformed_pc2(tmp_path, data, match):
    (tmp_path / "bad.pc2").write_bytes(data)
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(FormatError, match=match) as e:
        load(tmp_path / "bad.pc2")
    assert "bad.pc2" in str(e.value)


@pytest.mark.parametrize(
    "data, match",
    [
        (b"\0\0\0", "header needs 8 bytes, file has 3"),
        (_mdd(frames=0), "positive counts"),
        (_mdd(points=-1), "positive counts"),
        (_mdd()[:-1], r"2 frames x 3 points = 88 bytes, file has 87 \(truncated\)"),
        (_mdd(extra=2), "file has 96"),
        (struct.pack(">ii", 1 << 30, 1 << 30), "truncated"),
    ],
)
def test_malformed_mdd(tmp_path, data, match):
    (tmp_path / "bad.mdd").write_bytes(data)
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(FormatError, match=match):
        load(tmp_path / "bad.mdd")


def test_nan_in_cache(tmp_path):
    seq = as_float32(grid_sequence(3))
    save(seq, tmp_path / "n.pc2")
    data = bytearray((tmp_path / "n.pc2").read_bytes())
    data[32 + 12 * seq.n_vertices + 4 : 32 + 12 * seq.n_vertices + 8] = struct.pack("<f", float("nan"))
    (tmp_path / "n.pc2").write_bytes(bytes(data))
    with pytest.raises(FormatError, match="frame 1, vertex 0"):
        load(tmp_path / "n.pc2")


def test_uneven_mdd_times_warn(tmp_path):
    from meshseq import MeshWarning

    seq = as_float32(grid_sequence(3))
    save(seq, tmp_path / "u.mdd")
    data = bytearray((tmp_path / "u.mdd").read_bytes())
    data[8:20] = np.array([0.0, 0.1, 0.5], ">f4").tobytes()
    (tmp_path / "u.mdd").write_bytes(bytes(data))
    with pytest.warns(MeshWarning, match="not evenly spaced"):
        assert load(tmp_path / "u.mdd").fps == 4


def test_overwrite_and_inputs(tmp_path):
    seq = as_float32(grid_sequence(2))
    save(seq, tmp_path / "o.pc2")
    with pytest.raises(UsageError, match="exists"):
        save(seq, tmp_path / "o.pc2", overwrite=False)
    with pytest.raises(UsageError, match="input"):
        save(seq, tmp_path / "p.pc2", inputs=[tmp_path / "p.obj"])
    assert not (tmp_path / "p.pc2").exists()


@pytest.mark.parametrize("ext", ["pc2", "mdd"])
def test_companion_obj_with_the_same_faces_is_kept(tmp_path, ext):
    seq = as_float32(grid_sequence(3))
    save(seq[0], tmp_path / "rich.obj")
    rich = "mtllib rich.mtl\nvt 0 0\n" + (tmp_path / "rich.obj").read_text()
    (tmp_path / "rich.obj").write_text(rich)
    written = save(seq, tmp_path / f"rich.{ext}")
    assert tmp_path / "rich.obj" not in written
    assert (tmp_path / "rich.obj").read_text() == rich  # UVs and materials survive
    np.testing.assert_array_equal(load(tmp_path / f"rich.{ext}").vertices, seq.vertices)
    other = as_float32(grid_sequence(3, nx=5))
    assert tmp_path / "rich.obj" in save(other, tmp_path / f"rich.{ext}")  # other faces: rewritten
    np.testing.assert_array_equal(load(tmp_path / f"rich.{ext}").faces, other.faces)
