"""The add-on's subprocess runner (``meshseq_blender.core.EditJob``) outside Blender: progress lines, result, errors."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

import meshseq
from meshseq.pipeline import edit

from blenderhelpers import ROOT


def _load_core():
    """``meshseq_blender/core.py`` alone: the package's ``__init__`` needs bpy, core does not."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("meshseq_blender_core", ROOT / "blender" / "meshseq_blender" / "core.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


core = _load_core()

EXE = str(Path(sys.executable).parent / "meshseq")
SPEC = {"version": 1, "handles": {"bottom": {"group": "bottom"}, "top": {"group": "top"}},
        "keyframes": [{"frame": 4, "handles": {"top": {"translate": [0.2, 0.0, 0.0]}}}]}


@pytest.mark.slow
def test_edit_job_reports_progress_and_writes_what_meshseq_edit_gives(tmp_path):
    seq = meshseq.datasets.load("twist_bar", frames=8)
    meshseq.save(seq, tmp_path / "in.npz")
    job = core.EditJob(EXE, tmp_path / "in.npz", SPEC, tmp_path / "out.pc2")
    seen = []
    while (text := job.poll()) is not None:
        seen.append(text)
        time.sleep(0.05)
    out = meshseq.load(job.result(), faces=seq)
    assert any(ln.startswith("progress: editing") for ln in job.lines), job.lines
    assert all(t.startswith("meshseq: ") for t in seen)
    np.testing.assert_allclose(out.vertices, edit(seq, SPEC).vertices, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_edit_job_failure_carries_meshseqs_error_line(tmp_path):
    seq = meshseq.datasets.load("twist_bar", frames=4)
    meshseq.save(seq, tmp_path / "in.npz")
    bad = dict(SPEC, handles={"nose": {"group": "nose"}}, keyframes=[{"frame": 1, "handles": {"nose": {}}}])
    job = core.EditJob(EXE, tmp_path / "in.npz", bad, tmp_path / "out.pc2")
    with pytest.raises(core.MeshseqAddonError, match=r"^error: .*nose"):
        job.wait(timeout=120)


def test_find_meshseq_names_a_bad_preference(tmp_path):
    with pytest.raises(core.MeshseqAddonError, match="not found; set it in the add-on preferences"):
        core.find_meshseq(str(tmp_path / "nowhere" / "meshseq"))
    assert core.find_meshseq(EXE) == EXE
