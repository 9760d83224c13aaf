"""The streamed edit (``meshseq.spec.stream``): same frames as ``Editor.propagate``, read and written by chunks."""

from __future__ import annotations

import json

import numpy as np
import pytest

import meshseq
from meshseq.errors import UsageError
from meshseq.pipeline import edit_with_report
from meshseq.spec.stream import eta_line, stream_edit
from meshseq.streaming import ArrayFrames, LazySequence

from streamhelpers import SPEC, small_walker

pytest.importorskip("zarr")



@pytest.fixture(scope="module")
def walker():
    return small_walker()


class CountingFrames(ArrayFrames):
    """An in-memory source that records every range asked for."""

    def __init__(self, Vs):
        super().__init__(Vs)
        self.calls = []

    def read(self, a, b):
        self.calls.append((a, b))
        return super().read(a, b)


#: eq. (5) handle paths, no adaptive refinement (the defaults are compared in test_stream_defaults.py)
STREAMED = {"handle_paths": "curve", "refine_target": 0.0}


@pytest.mark.parametrize("solver", [STREAMED, {**STREAMED, "weights": "cotan", "refine_iterations": 1, "outside": "linear"},
                                    {**STREAMED, "propagation": "displacement"},
                                    {**STREAMED, "propagation": "local_translation"}])
@pytest.mark.slow
def test_streamed_edit_equals_propagate(tmp_path, walker, solver):
    ref, _ = edit_with_report(walker, SPEC, report=False, **solver)
    assert np.abs(ref.vertices - walker.vertices).max() > 0.05 * walker.diagonal * 0.1  # the edit moves things
    src = CountingFrames(walker.vertices)
    lazy = LazySequence(src, walker.faces, fps=walker.fps, groups=walker.groups)
    rep = stream_edit(lazy, SPEC, tmp_path / "e.zarr", chunk_frames=7, writer_options={"float32": False}, **solver)
    out = meshseq.load(tmp_path / "e.zarr")
    assert out.dtype == np.float64
    assert np.abs(out.read() - ref.vertices).max() <= 1e-10 * walker.diagonal
    # memory bounded by the chunk: no read of more than 7 frames, every frame read by the two passes only
    assert max(b - a for a, b in src.calls) <= 7
    hits = np.zeros(walker.n_frames, int)
    for a, b in src.calls:
        hits[a:b] += 1
    expected = np.full(walker.n_frames, 2)
    expected[[0, 6, 25]] += 1  # frame 0 and the keyframes are read once more, for the keyframe solves
    expected[[0, -1]] += 1  # the first and last frames once more, for the resume key of the zarr output
    assert np.array_equal(hits, expected)
    assert rep["keyframes"] == [6, 25] and rep["frames_reconstructed"] > 0 and rep["max_constraint_error"] < 1e-9


@pytest.mark.slow
def test_streamed_edit_writes_point_caches_and_refuses_what_it_cannot_stream(tmp_path, walker):
    ref, _ = edit_with_report(walker, SPEC, report=False, **STREAMED)
    with pytest.warns(meshseq.MeshWarning, match="not streamed"):  # volume = "offset": said, then run without
        stream_edit(walker, SPEC, tmp_path / "e.pc2", chunk_frames=5, volume="offset", **STREAMED)
    assert np.array_equal(meshseq.load(tmp_path / "e.pc2").vertices, ref.vertices.astype(np.float32))
    with pytest.raises(UsageError, match="appending writer"):
        stream_edit(walker, SPEC, tmp_path / "e.npz")
    with pytest.raises(UsageError, match="at least one keyframe"):
        stream_edit(walker, dict(SPEC, keyframes=[]), tmp_path / "f.zarr")
    assert not (tmp_path / "f.zarr").exists()


def test_eta_line():
    assert eta_line(100, 1000, 20.0) == "edit: 100/1000 frames, 5.0 frames/s, ETA 3m00s"
