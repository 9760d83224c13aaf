"""Propagate's progress reaches the page while the propagation runs, step by step (issue #16:
"Propagate's progress arrives in one burst at the end"), seen in headless Chromium.

The library's progress callback is gated: after each step the worker waits until the page has
*shown* that step's status text (a MutationObserver in the page records what it displays), so a
step that reaches the page only when the propagation ends fails the wait.  No fixed sleeps: every
wait is on the page's or the studio's state.
"""

from __future__ import annotations

import queue
import threading

import numpy as np
import pytest

from browserhelpers import CURRENT, TEXT_WATCH, WAIT_S, chromium_path, open_studio, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def shown(page) -> list[str]:
    return [t for _, t in page.evaluate("() => window.__texts")]


def test_propagate_progress_shows_each_step_while_it_runs(tmp_path):
    chromium_path()  # skips where Chromium is absent
    from playwright.sync_api import sync_playwright

    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    seq = twist_bar(frames=40, cross_divisions=4, length_divisions=8)
    y = seq.vertices[0, :, 1]
    studio = Studio(seq, port=0, workdir=tmp_path).start()
    s = studio.session
    CURRENT["studio"] = studio
    steps: queue.Queue = queue.Queue()
    release = threading.Event()
    stuck: list[str] = []
    orig = s.propagate

    stages: list[str] = []  # the library's stage at each step

    def gated_propagate(progress=None):
        def step(n_now=0, total=None, stage=None, part=None):
            progress(n_now, total, stage=stage, part=part)  # the studio's own: it returns once written
            stages.append(stage)
            release.clear()
            steps.put(s.state.status)
            if not release.wait(WAIT_S):  # the test has not seen it in the page
                stuck.append(s.state.status)

        return orig(progress=step)

    s.propagate = gated_propagate
    try:
        studio.post("create_handle", vertex=str(int(np.argmin(y))), name="base")
        studio.post("create_handle", vertex=str(int(np.argmax(y))), name="tip")
        studio.post("option", option="chunk_frames", value="8")
        studio.post("option", option="refine_target", value="0.3")  # some frames refined: that stage too
        studio.post("drag", name="tip", frame=10, translate="0.2 0 0", rotation="0 0 0", final=True)
        studio.post("drag", name="tip", frame=30, translate="0 0.2 0", rotation="0 0 0", final=True)
        assert studio.wait_idle(300) and not studio.errors, studio.errors
        assert s.options["chunk_frames"] == 8
        with sync_playwright() as pw:
            ctx, page = open_studio(pw, studio, tmp_path / "profile")
            try:
                page.evaluate("() => {" + TEXT_WATCH + "}")
                page.evaluate("() => window.__watch('propagate')")
                studio.post("propagate")
                seen_steps = []
                while True:
                    try:
                        want = steps.get(timeout=0.2)
                    except queue.Empty:
                        if studio.wait_idle(0):
                            break
                        continue
                    # the worker is held inside this step: the page must show its text now
                    wait_for(lambda: want in shown(page), what=f"the page to show {want!r} during the propagation")
                    seen_steps.append(want)
                    release.set()
                assert studio.wait_idle(WAIT_S) and not studio.errors, studio.errors
                wait_for(lambda: any(t == "bar 100" for t in shown(page)), what="the bar at 100 in the page")
                texts = shown(page)
            finally:
                ctx.close()
    finally:
        release.set()
        s.propagate = orig
        studio.stop()
    assert not stuck, f"steps never shown in the page: {stuck}"
    # every stage the library went through was on the page while it ran (set-up, frames, the
    # refinement and fold check after the last chunk, the report)
    for stage in ("keyframes", "handle paths", "rotations", "frames", "refinement", "fold check", "report"):
        assert stage in stages, (stage, stages)
    named = {"keyframes": "propagate: solving "}
    for stage in dict.fromkeys(stages):
        want = named.get(stage, f"propagate: {stage}")
        assert any(t.startswith(want) for t in seen_steps), (stage, seen_steps)
    frames = [t for t in seen_steps if t.startswith("propagate: frames ")]
    assert len(frames) >= 3, seen_steps  # 38 frames in chunks of 8: several steps
    done = [int(t.split()[2]) for t in frames]
    assert done == sorted(done) and done[-1] == seq.n_frames - 2, frames  # the 38 non-keyframes
    # the bar the page showed moved forward (values in the order the page showed them)
    bars = [float(t.split()[1]) for t in texts if t.startswith("bar ")]
    assert len(bars) >= 3 and bars[-1] == 100.0 and bars == sorted(bars), bars
