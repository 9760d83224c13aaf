"""``meshseq edit --stream --resume``: a real run killed (SIGKILL) mid-way, resumed, equals an uninterrupted one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import meshseq
from meshseq.streaming import stream_copy
from clihelpers import run_subprocess

pytest.importorskip("zarr")

FRAMES = 96
CHUNK = 4
#: the defaults (rotation handle paths, refinement where needed) and a low refine target, so that chunks
#: get refined from their neighbours' distortions (the state a resumed run must take over)
SPEC = {"version": 1, "solver": {"refine_target": 0.3},
        "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}, "hr": {"group": "foot_hr"}},
        "keyframes": [{"frame": 6, "handles": {"head": {"translate": [0, 0.3, 0.1]}}},
                      {"frame": 50, "influence": [30, 70],
                       "handles": {"head": {"translate": [0.1, -0.2, 0]}, "fl": {"translate": [0, 0.05, 0]}}},
                      {"frame": 85, "handles": {"head": {"translate": [0, 0.2, 0]}}}]}


def _committed(store) -> int:
    try:
        return int(json.loads((store / "zarr.json").read_text())["attributes"]["meshseq"]["frames"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("resume")
    stream_copy(meshseq.datasets.load("walker", frames=FRAMES, resolution=0.5), d / "in.zarr", float32=False)
    (d / "spec.json").write_text(json.dumps(SPEC))
    r = run_subprocess("edit", d / "in.zarr", d / "spec.json", "-o", d / "ref.zarr", "--stream",
                       "--chunk-frames", CHUNK, "--report", d / "ref.json")
    assert r.code == 0, r.err
    return d


@pytest.mark.slow
def test_killed_run_resumes_to_the_uninterrupted_output(case):
    d = case
    out, partial = d / "out.zarr", d / ".out.zarr.partial"
    cmd = [sys.executable, "-m", "meshseq", "edit", str(d / "in.zarr"), str(d / "spec.json"), "-o", str(out),
           "--stream", "--chunk-frames", str(CHUNK)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t_end = time.monotonic() + 240
        while _committed(partial) < 3 * CHUNK and p.poll() is None and time.monotonic() < t_end:
            time.sleep(0.005)
        os.kill(p.pid, signal.SIGKILL)
    finally:
        p.wait()
    done = _committed(partial)
    assert p.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert 0 < done < FRAMES and done % CHUNK == 0, done
    assert not out.exists()  # a killed run leaves no output, only the partial store

    other = d / "other.json"
    other.write_text(json.dumps(dict(SPEC, solver={"refine_target": 0.2})))
    r = run_subprocess("edit", d / "in.zarr", other, "-o", out, "--stream", "--chunk-frames", CHUNK, "--resume")
    assert r.code == 2 and "another run" in r.err and "without --resume" in r.err, r.err
    assert _committed(partial) == done  # refused without touching it

    r = run_subprocess("edit", d / "in.zarr", d / "spec.json", "-o", out, "--stream", "--chunk-frames", CHUNK,
                       "--resume", "--report", d / "out.json")
    assert r.code == 0, r.err
    rep, ref_rep = json.loads((d / "out.json").read_text()), json.loads((d / "ref.json").read_text())
    assert rep["resumed_from"] >= done > 0  # it continued, it did not start over
    assert rep["refined"] == ref_rep["refined"] and ref_rep["refined"]["frames"] > 0
    a, b = meshseq.load(out), meshseq.load(d / "ref.zarr")
    assert np.array_equal(a.read(), b.read())
    assert not partial.exists()
    assert "resume" not in json.loads((out / "zarr.json").read_text())["attributes"]["meshseq"]


def test_resume_needs_stream_and_a_zarr_output(case, cli):
    d = case
    r = cli("edit", d / "in.zarr", d / "spec.json", "-o", d / "x.pc2", "--stream", "--resume")
    assert r.code == 2 and "--resume: expected a .zarr output" in r.err, r.err
    r = cli("edit", d / "in.zarr", d / "spec.json", "-o", d / "y.zarr", "--resume")
    assert r.code == 2 and "go with --stream" in r.err, r.err
