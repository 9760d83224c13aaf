"""The streamed edit with the in-memory defaults (rotation handle paths, refinement where needed), resumed
runs and the Dask per-frame stage: each compared with ``Editor.propagate`` / an uninterrupted in-process run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import meshseq
from meshseq.errors import Interrupted
from meshseq.pipeline import edit_with_report
from meshseq.spacetime import Editor
from meshseq.spec import editor_from_spec
from meshseq.spec import load_spec
from meshseq.spec.stream import stream_edit
from meshseq.streaming import stream_copy
from shared_data import data_path

from streamhelpers import SPEC, small_walker

pytest.importorskip("zarr")

F64 = {"float32": False}


@pytest.fixture(scope="module")
def walker():
    return small_walker()


@pytest.fixture(scope="module")
def refined_ref(walker):
    """propagate with a low refine target: most in-between frames refined, counts spread over neighbours."""
    ed = editor_from_spec(walker, SPEC, refine_target=0.1)
    res = ed.propagate(report=False)
    assert np.count_nonzero(ed.refined) > 10 and ed.refined.max() == 8
    return res.sequence.vertices, ed.refined


def test_defaults_equal_propagate(tmp_path, walker):
    ref, rep = edit_with_report(walker, SPEC, report=True, quality=True)  # what `meshseq edit` runs
    out = stream_edit(walker, SPEC, tmp_path / "e.zarr", chunk_frames=7, writer_options=F64)
    assert out["handle_paths"] == "rotations" and out["streamed_solver"] == {}
    got = meshseq.load(tmp_path / "e.zarr").read()
    assert np.abs(got - ref.vertices).max() <= 1e-10 * walker.diagonal
    # the rotation paths matter here: eq. (5) paths put the handles elsewhere
    curve = stream_edit(walker, SPEC, tmp_path / "c.zarr", chunk_frames=7, writer_options=F64, handle_paths="curve")
    assert curve["handle_paths"] == "curve"
    assert np.abs(meshseq.load(tmp_path / "c.zarr").read() - got).max() > 1e-4 * walker.diagonal


def test_refinement_across_chunks_equals_propagate(tmp_path, walker, refined_ref):
    ref, counts = refined_ref
    rep = stream_edit(walker, SPEC, tmp_path / "e.zarr", chunk_frames=3, writer_options=F64, refine_target=0.1)
    assert rep["refined"] == {"frames": int(np.count_nonzero(counts)), "iterations": int(counts.sum())}
    assert np.abs(meshseq.load(tmp_path / "e.zarr").read() - ref).max() <= 1e-10 * walker.diagonal


class _Stop:
    """A progress callback that interrupts the run (as SIGINT / SIGTERM do) once ``at`` frames are done."""

    def __init__(self, at):
        self.at = at

    def __call__(self, done, total, seconds):
        if done >= self.at:
            raise Interrupted(15)


@pytest.mark.slow
@pytest.mark.parametrize("at", [15, 21])
def test_interrupted_run_resumes_to_the_uninterrupted_output(tmp_path, walker, refined_ref, at):
    ref, counts = refined_ref
    out = tmp_path / "e.zarr"
    with pytest.raises(Interrupted):
        stream_edit(walker, SPEC, out, chunk_frames=3, writer_options=F64, refine_target=0.1, progress=_Stop(at))
    partial = tmp_path / ".e.zarr.partial"
    meta = json.loads((partial / "zarr.json").read_text())["attributes"]["meshseq"]
    assert meta["frames"] == at and not out.exists()
    rep = stream_edit(walker, SPEC, out, chunk_frames=3, writer_options=F64, refine_target=0.1, resume=True)
    assert rep["resumed_from"] == at
    assert rep["refined"] == {"frames": int(np.count_nonzero(counts)), "iterations": int(counts.sum())}
    assert np.abs(meshseq.load(out).read() - ref).max() <= 1e-10 * walker.diagonal
    assert not partial.exists()
    # without resume a partial output is started over; with another spec it is refused
    with pytest.raises(Interrupted):
        stream_edit(walker, SPEC, tmp_path / "f.zarr", chunk_frames=3, refine_target=0.1, progress=_Stop(at))
    with pytest.raises(meshseq.errors.UsageError, match="another run"):
        stream_edit(walker, SPEC, tmp_path / "f.zarr", chunk_frames=3, refine_target=0.2, resume=True)
    rep = stream_edit(walker, SPEC, tmp_path / "f.zarr", chunk_frames=3, refine_target=0.1)
    assert rep["resumed_from"] == 0


def test_dask_two_workers_equal_in_process(tmp_path, walker, refined_ref):
    pytest.importorskip("distributed")
    ref, counts = refined_ref
    stream_copy(walker, tmp_path / "in.zarr", float32=False)
    rep = stream_edit(tmp_path / "in.zarr", SPEC, tmp_path / "d.zarr", chunk_frames=5, writer_options=F64,
                      refine_target=0.1, workers=2)
    assert rep["timings"]["dask"]["workers"] == 2
    # both workers got chunks (each spent part of the stage in tasks)
    busy = rep["timings"]["dask"]["worker_busy"]
    assert len(busy) == 2 and all(0 < b <= 1.0 for b in busy.values())
    assert rep["refined"] == {"frames": int(np.count_nonzero(counts)), "iterations": int(counts.sum())}
    assert np.abs(meshseq.load(tmp_path / "d.zarr").read() - ref).max() <= 1e-10 * walker.diagonal


@pytest.mark.realdata
def test_real_data_defaults_equal_propagate(tmp_path):
    """Horse gallop, the quality example (defaults only; one frame refined): streamed in chunks of 5.

    The in-memory edit also repairs folded in-between frames (refine.repair_folds, which needs the
    frames around a fold at once); the streamed one repairs keyframes only, so those frames are
    compared apart and every other frame must agree."""
    root = data_path("horse_gallop/obj")
    seq = meshseq.load(root)
    spec = load_spec(Path(__file__).resolve().parents[2] / "examples/quality/horse_head_hoof.toml")
    ed = editor_from_spec(seq, spec)
    ref = ed.propagate(report=False).sequence.vertices
    rep = stream_edit(seq, spec, tmp_path / "h.zarr", chunk_frames=5, writer_options=F64)
    assert rep["handle_paths"] == "rotations" and rep["refined"]["frames"] >= 1 and rep["fold_repair"] == "keyframes"
    got = meshseq.load(tmp_path / "h.zarr").read()
    same = np.ones(seq.n_frames, bool)
    same[ed.fold_repaired] = False
    assert same.sum() >= seq.n_frames // 2  # 36 of 48 on this machine
    assert np.abs(got[same] - ref[same]).max() <= 1e-10 * seq.diagonal


def test_in_process_run_does_not_import_dask(tmp_path):
    import subprocess
    import sys

    code = ("import sys, json, meshseq\n"
            "from meshseq.spec.stream import stream_edit\n"
            "w = meshseq.datasets.load('walker', frames=30, resolution=0.5)\n"
            f"stream_edit(w, json.loads({json.dumps(json.dumps(SPEC))}), {str(tmp_path / 'e.zarr')!r})\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
