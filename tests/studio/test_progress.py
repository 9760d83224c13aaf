"""Propagate's progress on the status line: every stage of the library shows, in order, written by
one thread (issue #16: the progress clock and the worker both wrote the status line, so a stale
"solving keyframes" could land over "frames 32 of 173").  No browser: a fake tab (``tabhelpers``)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.studio.app import Studio
from meshseq.studio.progress import STAGES, ProgressLine, stage_text
from meshseq.studio.state import TabState
from tabhelpers import fake_tab

ORDER = list(STAGES)


def stage_of(text: str) -> str | None:
    """The stage a status text shows (None: not a propagate step)."""
    if text.startswith("another tab: "):
        text = text[len("another tab: "):]
    if not text.startswith("propagate: ") or text.startswith("propagate: waiting"):
        return None
    body = text[len("propagate: "):]
    if body.startswith("solving "):
        return "keyframes"
    return next(s for s in sorted(ORDER, key=len, reverse=True) if body.startswith(s))


@pytest.fixture
def writes(monkeypatch):
    """Every write of a tab's status line: (thread, tab serial, text), in order."""
    out: list[tuple[str, int, str]] = []
    lock = threading.Lock()
    plain = TabState.__setattr__

    def record(self, name, value):
        if name == "status" and hasattr(self, "serial"):
            with lock:
                out.append((threading.current_thread().name, self.serial, value))
        plain(self, name, value)

    monkeypatch.setattr(TabState, "__setattr__", record)
    return out


@pytest.mark.slow  # a studio and a propagation: ~5 s
def test_propagate_status_one_writer_every_stage_in_order(writes, monkeypatch):
    seq = twist_bar(frames=24, cross_divisions=4, length_divisions=8)
    y = seq.vertices[0, :, 1]
    st = Studio(seq, port=0).start()
    try:
        view = fake_tab(st)
        slow = view.refresh_text

        def refresh_text():  # a slow page: wide windows for two writers to overlap
            time.sleep(0.005)
            slow()

        monkeypatch.setattr(view, "refresh_text", refresh_text)
        from meshseq.spacetime.editor import Editor
        solve = Editor._canonical_solutions

        def slow_keyframes(self, frames, **kw):  # long enough for a clock to tick during the keyframes
            time.sleep(0.8)
            return solve(self, frames, **kw)

        monkeypatch.setattr(Editor, "_canonical_solutions", slow_keyframes)
        st.post("create_handle", vertex=str(int(np.argmin(y))), name="base")
        st.post("create_handle", vertex=str(int(np.argmax(y))), name="tip")
        st.post("option", option="chunk_frames", value="4")
        st.post("option", option="refine_target", value="0.3")  # some frames refined
        st.post("drag", name="tip", frame=7, translate="0.3 0 0", rotation="0 0 0", final=True)
        st.post("drag", name="tip", frame=16, translate="0 0.3 0", rotation="0 0 0", final=True)
        assert st.wait_idle(120) and not st.errors, st.errors
        me = view.tab.serial
        del writes[:]
        st.post("propagate")
        assert st.wait_idle(120) and not st.errors, st.errors
    finally:
        st.stop()
    mine = [(th, text) for th, serial, text in writes if serial == me]
    first = next(i for i, (_, t) in enumerate(mine) if t == "propagate: starting")
    last = next(i for i, (_, t) in enumerate(mine) if t.startswith("propagated "))
    steps = mine[first:last]
    # one writer from the first step to the last (the final text is the worker's, after it stopped)
    assert {th for th, _ in steps} == {"meshseq-studio-progress"}, sorted({th for th, _ in steps})
    assert all(not t.startswith("propagate:") for _, t in mine[last + 1:]), mine[last:]
    # every stage of the library, in the library's order: never back to an earlier one
    stages = [stage_of(t) for _, t in steps]
    assert None not in stages, steps
    idx = [ORDER.index(s) for s in stages]
    assert idx == sorted(idx), stages
    for s in ("starting", "keyframes", "handle paths", "rotations", "frames", "refinement", "fold check", "report"):
        assert s in stages, (s, stages)
    # the keyframe solve shows its steps (each ALS iteration and the fold repair: 2 keyframes in one
    # batch, the start + 10 iterations + the repair), rising to the last
    kst = [tuple(map(int, t.split(", step ")[1].split(" — ")[0].split(" of "))) for _, t in steps
           if stage_of(t) == "keyframes" and ", step " in t]
    assert kst and kst == sorted(kst) and kst[-1][0] == kst[-1][1] == 12 and len(set(kst)) >= 6, kst
    # the handle paths show their three steps (root frames, eq. 5 curves, rotation paths' build)
    hp = [t.split(" — ")[0] for _, t in steps if stage_of(t) == "handle paths"]
    assert [f"propagate: handle paths {k} of 3 steps" for k in (1, 2, 3)] == [t for t in hp if " of " in t], hp
    # the frame counts rise to the frames solved, one text per chunk of 4
    frames = [int(t.split()[2]) for _, t in steps if stage_of(t) == "frames"]
    assert frames == sorted(frames) and frames[-1] == seq.n_frames - 2 and len(set(frames)) >= 5, frames


def test_progress_line_writes_each_step_before_the_worker_goes_on():
    written: list[tuple[str, str, float]] = []

    def write(text, value):
        time.sleep(0.002)
        written.append((threading.current_thread().name, text, value))

    line = ProgressLine(write, n_keyframes=2, period=0.05).start()
    steps = [dict(stage="keyframes", part=(0, 2)), dict(stage="handle paths"), dict(stage="rotations"),
             dict(n_done_now=0, total=9, stage="frames")]
    steps += [dict(n_done_now=3, stage="frames")] * 3
    steps += [dict(stage="refinement", part=(k, 4)) for k in range(5)]
    steps += [dict(stage="fold check", part=(k, 9)) for k in (0, 4, 8)]
    steps += [dict(stage="fold repair", part=(k, 2)) for k in range(3)] + [dict(stage="report")]
    frames = 0
    for kw in steps:
        line(**kw)
        if kw["stage"] == "frames":
            frames = kw.get("total") is None and frames + kw["n_done_now"] or 0
        # the step is on the line when the call returns: the text the worker would read is this step's
        assert written[-1][1] == stage_text(kw["stage"], kw.get("part"), (frames, 9), 2), (kw, written[-1])
    line.close()
    n = len(written)
    time.sleep(0.2)
    assert len(written) == n  # nothing written after close
    assert {th for th, _, _ in written} == {"meshseq-studio-progress"}
    values = [v for _, _, v in written]
    assert values == sorted(values) and values[-1] <= 100.0, values


def test_a_stage_without_steps_shows_its_seconds():
    now = [0.0]
    written = []
    line = ProgressLine(lambda t, v: written.append((t, v)), n_keyframes=1, period=0.01, clock=lambda: now[0]).start()
    line(stage="keyframes")
    now[0] = 2.4
    t_end = time.monotonic() + 10
    while written[-1][0] != "propagate: solving 1 keyframe(s) — 2 s" and time.monotonic() < t_end:
        time.sleep(0.01)
    line.close()
    assert written[-1][0] == "propagate: solving 1 keyframe(s) — 2 s"
    assert written[-1][1] > written[-2][1]  # the bar creeps on with the seconds


def test_the_bar_never_goes_back_when_a_stage_that_crept_gets_its_first_count():
    """A stage announced without a count creeps with the seconds; its first counted step (handle paths
    1 of 3 after a long root-frame build) must not pull the bar back."""
    now = [0.0]
    written = []
    line = ProgressLine(lambda t, v: written.append((t, v)), n_keyframes=1, period=0.01, clock=lambda: now[0]).start()
    line(stage="handle paths")
    now[0] = 20.0  # the creep nearly fills the stage's share
    t_end = time.monotonic() + 10
    while not written[-1][0].endswith("— 20 s") and time.monotonic() < t_end:
        time.sleep(0.01)
    crept = written[-1][1]
    line(stage="handle paths", part=(1, 3))
    line.close()
    assert written[-1][0] == "propagate: handle paths 1 of 3 steps"
    assert crept > 22.0 and written[-1][1] >= crept, written
