"""Files meshseq's appending writers build frame chunk by frame chunk (issue 13: Alembic samples as they
come, USD value clips), read by Blender's own importers: the positions Blender evaluates at each frame
are the float32 frames given, in world space with the up axis applied."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq
from meshseq.streaming import open_writer

from blenderhelpers import run_blender
from shared_data import data_path

pytestmark = pytest.mark.realdata  # the elastic cow from ../shared/data

FRAMES, START, FPS = 7, 5, 25.0
Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # Blender turns a Y-up file Z up
CASES = {"abc_appended": (".abc", "+Z", lambda V: V), "usd_clips_y": (".usdc", "+Y", lambda V: V @ Y_TO_Z.T),
         "usd_clips_z": (".usda", "+Z", lambda V: V)}


@pytest.fixture(scope="module")
def read_back(blender_python, tmp_path_factory):
    out = tmp_path_factory.mktemp("blender_appending")
    cow = meshseq.load(data_path("elastic_cow", "elastic_cow.mdd"))[:FRAMES]
    cow = cow.replace(start_frame=START, fps=FPS, name="cow")
    files, seqs = [], {}
    for name, (ext, up, _) in CASES.items():
        seq = cow.replace(up=up)
        path = out / f"{name}{ext}"
        with open_writer(path, seq, FRAMES) as w:
            for a in range(0, FRAMES, 3):  # chunks of 3, 3, 1
                w.append(seq.vertices[a : a + 3])
        seqs[name] = seq
        files.append({"name": name, "path": str(path), "kind": ext.lstrip(".")[:3], "obj": "", "fps": FPS,
                      "frames": list(range(START, START + FRAMES))})
    run_blender(blender_python, "drive_readers.py", {"out": str(out), "files": files}, out)
    return {n: dict(np.load(out / f"{n}.npz")) for n in CASES}, seqs


@pytest.mark.parametrize("name", list(CASES))
def test_blender_reads_appended_frames(read_back, name):
    got, seqs = read_back
    want = CASES[name][2](seqs[name].vertices.astype(np.float32).astype(np.float64))
    err = np.abs(got[name]["world"] - want).max()
    print(f"{name}: Blender world positions vs the frames appended: max |dx| = {err:.3g}")
    assert err <= 1e-6 * max(1.0, np.abs(want).max())
    # not all frames alike: a reader showing frame 0 throughout would fail
    assert np.abs(got[name]["world"][-1] - got[name]["world"][0]).max() > 1e-3
