"""Output protection in the library: what a read touches, and writers that never replace or delete it."""

from __future__ import annotations

import os

import numpy as np
import pytest
from iohelpers import as_float32, grid_sequence

from meshseq import UsageError
from meshseq.io import check_sequence_output, files_read, load, save


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def frames(tmp_path):
    """``frames/f_0000.obj`` .. ``f_0002.obj``: a 3-frame OBJ sequence."""
    save(grid_sequence(3), tmp_path / "frames" / "f_%04d.obj")
    return tmp_path / "frames"


def test_files_read_obj_sequence(frames):
    files = [frames / f"f_{k:04d}.obj" for k in range(3)]
    assert files_read(frames) == files + [frames]                   # the files, then their folder
    assert files_read(str(frames / "f_%04d.obj")) == files + [frames]
    assert files_read(str(frames / "*.obj")) == files + [frames]
    assert files_read(str(frames / "none_%04d.obj")) == []          # nothing matches: load will say so


def test_files_read_point_caches_and_single_files(tmp_path):
    seq = as_float32(grid_sequence(2))
    save(seq, tmp_path / "c.pc2", sidecar=False)
    assert files_read(tmp_path / "c.pc2") == [tmp_path / "c.pc2", tmp_path / "c.obj"]
    save(seq, tmp_path / "c.pc2")                                   # with the fps sidecar, which the reader reads
    assert files_read(tmp_path / "c.pc2") == [tmp_path / "c.pc2", tmp_path / "c.obj", tmp_path / "c.pc2.json"]
    assert files_read(tmp_path / "c.mdd", faces=tmp_path / "t.obj") == [tmp_path / "c.mdd", tmp_path / "t.obj"]
    assert files_read(tmp_path / "c.mdd", faces=seq.faces) == [tmp_path / "c.mdd"]   # an array is no file
    assert files_read(tmp_path / "s.npz") == [tmp_path / "s.npz"]
    assert files_read(tmp_path / "s.xyz") == [tmp_path / "s.xyz"]   # unknown extension: load will say so


@pytest.mark.parametrize(
    "out",
    [
        "frames",                  # the folder being read would be replaced
        "frames/f_%04d.obj",       # the same names: written over
        "frames/f_%02d.obj",       # another width, same numbers: matches the inputs, stale ones deleted
        "frames/g_%04d.obj",       # new files inside a folder that is read
    ],
)
def test_sequence_writer_refuses_inputs(frames, tmp_path, monkeypatch, out):
    monkeypatch.chdir(tmp_path)
    reads = files_read("frames")
    before = _snapshot(tmp_path)
    with pytest.raises(UsageError, match=r"refusing to write into or over the input"):
        check_sequence_output(out, reads)
    with pytest.raises(UsageError, match=r"refusing to write into or over the input"):
        save(grid_sequence(1), out, inputs=reads)
    assert _snapshot(tmp_path) == before


def test_pattern_writer_never_deletes_a_stale_input(frames, tmp_path):
    # reading only frame 2 (a glob), writing a 2-frame pattern over the same names would delete f_0002.obj
    reads = files_read(str(frames / "f_0002.ob[j]"))
    assert reads == [frames / "f_0002.obj", frames]
    before = _snapshot(tmp_path)
    with pytest.raises(UsageError, match=r"f_0002\.obj is read"):
        save(grid_sequence(2), frames / "f_%04d.obj", inputs=[frames / "f_0002.obj"])
    assert _snapshot(tmp_path) == before
    # a pattern elsewhere, or one that matches no input, is fine
    assert len(save(grid_sequence(2), tmp_path / "out" / "f_%04d.obj", inputs=reads)) == 2
    assert len(save(grid_sequence(2), frames / "g_%04d.obj", inputs=[frames / "f_0002.obj"])) == 2


def test_folder_writer_refuses_an_input_below_it(tmp_path):
    save(grid_sequence(2), tmp_path / "out")
    inside = tmp_path / "out" / "frame_0001.obj"
    with pytest.raises(UsageError, match="frame_0001.obj is read"):
        save(grid_sequence(3), tmp_path / "out", inputs=[inside])
    assert load(tmp_path / "out").n_frames == 2
    assert len(save(grid_sequence(3), tmp_path / "out2", inputs=[inside])) == 3


def test_check_sequence_output_ignores_other_formats(tmp_path):
    check_sequence_output(tmp_path / "x.npz", [tmp_path / "x.npz"])  # single files: check_output's job
    with pytest.raises(UsageError, match="unknown extension"):
        check_sequence_output(tmp_path / "x.xyz", [])


@pytest.mark.parametrize(
    "target, existing",
    [
        ("o.npz", "o.npz"),
        ("o.pc2", "o.obj"),                # the OBJ written beside a point cache
        ("p/k_%02d.obj", "p/k_07.obj"),    # a stale frame the pattern would delete
        ("d", "d/frame_0000.obj"),         # a folder that would be replaced
    ],
)
def test_overwrite_hint_reaches_every_target(tmp_path, target, existing):
    e = tmp_path / existing
    e.parent.mkdir(parents=True, exist_ok=True)
    save(as_float32(grid_sequence(1, nx=5)), e)
    before = _snapshot(tmp_path)
    seq = as_float32(grid_sequence(2))
    with pytest.raises(UsageError, match=r"output exists \(pass overwrite=True to replace it\)"):
        save(seq, os.fspath(tmp_path / target), overwrite=False)
    with pytest.raises(UsageError, match=r"output exists \(use --force to replace it\)$") as err:
        save(seq, os.fspath(tmp_path / target), overwrite=False, overwrite_hint="use --force")
    assert "overwrite=True" not in str(err.value)
    assert _snapshot(tmp_path) == before
    save(seq, os.fspath(tmp_path / target))
    np.testing.assert_array_equal(load(os.fspath(tmp_path / target)).vertices, seq.vertices)


def test_inputs_given_as_sequence_specs_stand_for_their_files(frames, tmp_path):
    before = _snapshot(tmp_path)
    pattern = str(frames / "f_%04d.obj")
    for spec in (pattern, str(frames / "*.obj"), frames):
        with pytest.raises(UsageError, match="input"):
            save(grid_sequence(1), frames / "f_0001.obj", inputs=[spec])     # one file of the sequence
        with pytest.raises(UsageError, match="input"):
            save(grid_sequence(2), pattern, inputs=[spec])
        with pytest.raises(UsageError, match="input"):
            check_sequence_output(frames / "g_%04d.obj", [spec])
    assert _snapshot(tmp_path) == before
    assert len(save(grid_sequence(2), tmp_path / "elsewhere", inputs=[pattern])) == 2
