"""The streamed edit's INFO log (``meshseq.spec.stream``): one line per pass-1 chunk and per written pass-2
chunk, which long runs (and ``bench_scale.py --memory``) read for per-chunk rate and memory.  The logged
refinement counts are checked against ``Editor.propagate``'s own per-frame counts, not against the code."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest

from meshseq.spec import editor_from_spec
from meshseq.spec.stream import stream_edit

from streamhelpers import SPEC, small_walker

pytest.importorskip("zarr")


def test_log_lines_cover_every_chunk_with_its_refinement(tmp_path, caplog):
    walker = small_walker()
    ed = editor_from_spec(walker, SPEC, refine_target=0.1)
    ed.propagate(report=False)
    counts = np.asarray(ed.refined)
    assert np.count_nonzero(counts) > 10  # refinement spread over several chunks
    T, size = walker.n_frames, 5
    with caplog.at_level(logging.INFO, logger="meshseq.spec.stream"):
        stream_edit(walker, SPEC, tmp_path / "e.zarr", chunk_frames=size, refine_target=0.1)
    msgs = [r.getMessage() for r in caplog.records if r.name == "meshseq.spec.stream"]
    p1 = [tuple(map(int, m.groups())) for m in (re.match(r"pass 1: frames (\d+)-(\d+) of (\d+)", x) for x in msgs) if m]
    p2 = [tuple(map(int, m.groups())) for m in
          (re.match(r"pass 2: frames (\d+)-(\d+) of (\d+) written, (\d+) refined \((\d+) iterations\)", x) for x in msgs) if m]
    want = [(a, min(a + size, T)) for a in range(0, T, size)]
    assert [(a, e) for a, e, _ in p1] == want and {t for *_, t in p1} == {T}
    assert [(a, e) for a, e, *_ in p2] == want
    for a, e, t, frames, its in p2:
        assert (frames, its) == (int(np.count_nonzero(counts[a:e])), int(counts[a:e].sum())), (a, e)
