"""The native NPZ format and the load/save dispatch."""

from __future__ import annotations

import io as _stdio
import sys

import numpy as np
import pytest
from iohelpers import grid_sequence

import meshseq
from meshseq import FormatError, MeshSequence, UsageError
from meshseq.io import FORMATS, load, save, supported_extensions


def _seq_with_groups():
    seq = grid_sequence(4, fps=12.5, name="wavy grid")
    return seq.replace(groups={"left": [0, 4, 8], "corner": [11]})


@pytest.mark.parametrize("compressed", [False, True])
def test_npz_round_trip_exact(tmp_path, compressed):
    seq = _seq_with_groups()
    save(seq, tmp_path / "s.npz", compressed=compressed)
    back = load(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == 12.5 and back.name == "wavy grid"
    assert set(back.groups) == {"left", "corner"}
    np.testing.assert_array_equal(back.groups["left"], [0, 4, 8])
    with np.load(tmp_path / "s.npz", allow_pickle=False) as z:
        assert {"vertices", "faces", "fps", "name", "group/left", "group/corner"} <= set(z.files)


def test_npz_float32_int32_and_single_frame(tmp_path):
    seq = grid_sequence(3)
    np.savez(tmp_path / "r.npz", vertices=seq.vertices.astype(np.float32), faces=seq.faces.astype(np.int32))
    back = load(tmp_path / "r.npz")
    assert back.vertices.dtype == np.float64 and back.faces.dtype == np.int64 and back.fps == 30
    np.testing.assert_array_equal(back.vertices, seq.vertices.astype(np.float32))
    np.savez(tmp_path / "one.npz", vertices=seq.vertices[0], faces=seq.faces)
    assert load(tmp_path / "one.npz").n_frames == 1


@pytest.mark.parametrize(
    "arrays, match",
    [
        ({"faces": np.zeros((1, 3), int)}, "missing key 'vertices'"),
        ({"vertices": np.zeros((2, 3, 3))}, "missing key 'faces'"),
        ({"vertices": np.zeros((2, 3, 2)), "faces": [[0, 1, 2]]}, "key 'vertices'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1]]}, "key 'faces'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0.0, 1, 2]]}, "key 'faces'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 3]]}, "out of range"),
        ({"vertices": np.full((2, 3, 3), np.nan), "faces": [[0, 1, 2]]}, "finite"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 2]], "fps": -3.0}, "key 'fps'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 2]], "fps": [1.0, 2.0]}, "key 'fps'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 2]], "name": 3}, "key 'name'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 2]], "group/a": [0.5]}, "key 'group/a'"),
        ({"vertices": np.zeros((2, 3, 3)), "faces": [[0, 1, 2]], "group/a": [7]}, "group/a"),
    ],
)
def test_npz_bad_keys(tmp_path, arrays, match):
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(FormatError, match=match) as e:
        load(tmp_path / "bad.npz")
    assert "bad.npz" in str(e.value)


def test_npz_not_an_archive(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(FormatError, match="expected an .npz archive"):
        load(tmp_path / "junk.npz")
    buf = _stdio.BytesIO()
    np.save(buf, np.zeros(3))
    (tmp_path / "arr.npz").write_bytes(buf.getvalue())
    with pytest.raises(FormatError, match="single .npy"):
        load(tmp_path / "arr.npz")
    obj = np.array([{"a": 1}], dtype=object)
    np.savez(tmp_path / "pickled.npz", vertices=obj, faces=obj)
    with pytest.raises(FormatError, match="npz"):
        load(tmp_path / "pickled.npz")


# -- dispatch ------------------------------------------------------------------


def test_unknown_extension_lists_supported(tmp_path):
    (tmp_path / "x.stl").write_text("solid")
    with pytest.raises(UsageError, match=r"unknown extension '\.stl'.*\.obj.*\.pc2.*\.usd.*\.glb.*\.abc"):
        load(tmp_path / "x.stl")
    with pytest.raises(UsageError, match="unknown extension"):
        save(grid_sequence(1), tmp_path / "y.fbx")
    assert ".usda" in supported_extensions() and ".zarr" in supported_extensions() and len(FORMATS) == 10


def test_missing_file_and_bad_arguments(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        load(tmp_path / "nothing.pc2")
    save(grid_sequence(1), tmp_path / "g.npz")
    with pytest.raises(UsageError, match="fps"):
        load(tmp_path / "g.npz", fps=0)
    with pytest.raises(UsageError, match="fps"):
        load(tmp_path / "g.npz", fps="fast")
    with pytest.raises(UsageError, match=r"unknown option\(s\) prim"):
        load(tmp_path / "g.npz", prim="/x")
    with pytest.raises(UsageError, match=r"unknown option\(s\) colour.*expected overwrite, inputs, compressed"):
        save(grid_sequence(1), tmp_path / "h.npz", colour=True)
    with pytest.raises(UsageError, match="MeshSequence"):
        save(np.zeros((1, 3, 3)), tmp_path / "h.npz")


def test_top_level_load_save(tmp_path):
    seq = _seq_with_groups()
    assert meshseq.save(seq, tmp_path / "t.npz") == [tmp_path / "t.npz"]
    back = meshseq.load(tmp_path / "t.npz")
    assert isinstance(back, MeshSequence) and back.fps == 12.5 and back.name == "wavy grid"
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.groups["corner"], [11])
    assert meshseq.load(tmp_path / "t.npz", fps=60).fps == 60     # fps= wins over the file's


def test_atomic_write_leaves_target_untouched_on_error(tmp_path, monkeypatch):
    save(grid_sequence(1), tmp_path / "keep.npz")
    before = (tmp_path / "keep.npz").read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(RuntimeError):
        save(grid_sequence(2), tmp_path / "keep.npz")
    assert (tmp_path / "keep.npz").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.npz"]


@pytest.mark.parametrize("ext, module", [(".usda", "pxr"), (".abc", "alembic3d")])
def test_missing_optional_dependency(tmp_path, monkeypatch, ext, module):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    (tmp_path / f"x{ext}").write_bytes(b"whatever")
    with pytest.raises(UsageError, match=rf"^reading \{ext[:4]} needs .*: pip install 'meshseq\[(usd|alembic)\]'$"):
        load(tmp_path / f"x{ext}")
    with pytest.raises(UsageError, match="^writing .* needs"):
        save(grid_sequence(2), tmp_path / f"y{ext}")
    assert not (tmp_path / f"y{ext}").exists()


def test_missing_pygltflib_only_blocks_writing(tmp_path, monkeypatch):
    save(grid_sequence(3), tmp_path / "g.glb")
    monkeypatch.setitem(sys.modules, "pygltflib", None)
    assert load(tmp_path / "g.glb").n_frames == 3  # the reader needs no third-party package
    with pytest.raises(UsageError, match=r"writing \.gltf/\.glb needs pygltflib: pip install 'meshseq\[gltf\]'"):
        save(grid_sequence(2), tmp_path / "h.glb")
