"""Does a second, idle tab slow a drag?  The studio's round trip with one tab and with two, in one run.

One websocket tab (``_wiretab.WireTab``: viser's protocol, no page) drags the gizmo of the crane
(10002 vertices; ``BENCH_TABS_SET=horse|crane|elephant``) at viser's maximum pose rate (one every
50 ms) at a keyframe, with the default solver options (a spec of handles and keyframes only).
Three cases, interleaved over ``BENCH_TABS_RUNS`` rounds (3 by default), each drag
``BENCH_TABS_SECONDS`` long (4 s):

* *alone* — the dragging tab is the only one;
* *idle tab, other frame* — a second tab is open at another frame (it is sent nothing per pose);
* *idle tab, same frame* — a second tab looks at the dragged frame (it is sent every mesh update).

Per case: round trip (pose sent → next mesh update received by the dragging tab), median and p90
over all rounds, the median of the per-round ratios to *alone* (paired: the rounds are interleaved),
updates per second, the studio process's CPU time per pose sent (``time.process_time``) and the
worker thread's CPU time per pose job it ran (``time.thread_time``: the solve and the redraws of
every tab, what a second tab could add to).  Writes ``docs/benchmarks.md``, section *studio-tabs*.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _report import DATA, machine, write_section
from _wiretab import WireTab

SET = os.environ.get("BENCH_TABS_SET", "crane")
RUNS = int(os.environ.get("BENCH_TABS_RUNS", "3"))
SECONDS = float(os.environ.get("BENCH_TABS_SECONDS", "4"))
CASES = ("alone", "idle tab, other frame", "idle tab, same frame")


def sequence():
    from meshseq import load

    if SET == "horse":
        return "horse gallop", load(DATA / "horse_gallop" / "obj")
    if SET == "elephant":
        return "elephant gallop", load(DATA / "elephant_gallop" / "elephant_gallop.npz")
    return "crane", load(DATA / "crane" / "crane.pc2", faces=DATA / "crane" / "crane.obj")


def main() -> None:
    from meshseq.studio.app import Studio

    label, seq = sequence()
    seq = seq.replace(name="bench")
    up = seq.vertices[0] @ np.array([0.0, 1.0, 0.0])
    top, bottom = int(np.argmax(up)), int(np.argmin(up))
    T = seq.n_frames
    k = T // 3
    other = (2 * T) // 3
    lift = 0.02 * seq.diagonal
    out = {c: {"rts": [], "ups": [], "cpu": [], "job": [], "med": []} for c in CASES}
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        studio = Studio(seq, port=0, workdir=Path(tmp)).start()
        try:
            studio.post("region", radius=str(0.06 * seq.diagonal))
            studio.post("create_handle", vertex=str(bottom), name="bottom")
            studio.post("create_handle", vertex=str(top), name="top")
            assert studio.wait_idle(900) and studio.session.solver_ready, studio.errors
            run, jobs = studio._worker._fn, []

            def timed(job):  # the worker thread's CPU time of every drag pose job
                c = time.thread_time()
                try:
                    return run(job)
                finally:
                    if job[0] == "drag" and not job[1].get("final"):
                        jobs.append(time.thread_time() - c)

            studio._worker._fn = timed
            with WireTab(studio, seq.n_vertices) as drag_tab:
                drag_tab.look_at("top", k)
                drag_tab.drag(1.0, lift / 4)  # the keyframe exists and is warm before the rounds
                for r in range(RUNS):
                    order = CASES if r % 2 == 0 else CASES[::-1]
                    for case in order:
                        loads.append(os.getloadavg()[0])
                        idle = None if case == "alone" else WireTab(studio, seq.n_vertices).__enter__()
                        try:
                            if idle is not None:
                                idle.look_at(None, k if case.endswith("same frame") else other)
                            c0 = time.process_time()
                            jobs.clear()
                            w = drag_tab.drag(SECONDS, lift)
                            cpu = (time.process_time() - c0) / max(w["events"], 1)
                            if idle is not None and case.endswith("same frame"):
                                assert idle.recv, "the idle tab at the dragged frame got no mesh update"
                        finally:
                            if idle is not None:
                                idle.__exit__(None, None, None)
                        out[case]["rts"] += w["rts"]
                        out[case]["ups"].append(w["ups"])
                        out[case]["cpu"].append(cpu)
                        out[case]["job"].append(statistics.median(jobs))
                        out[case]["med"].append(statistics.median(w["rts"]))
                        print(f"round {r} {case}: median {1000 * statistics.median(w['rts']):.0f} ms, "
                              f"{w['ups']:.1f} updates/s, cpu {1000 * cpu:.1f} ms/pose, worker "
                              f"{1000 * out[case]['job'][-1]:.1f} ms/job, load {loads[-1]:.1f}",
                              flush=True)
            assert not studio.errors, studio.errors
        finally:
            studio.stop()
    rows = []
    for c in CASES:
        rts = np.asarray(out[c]["rts"]) * 1000
        med = float(np.median(rts))
        paired = statistics.median(m / a for m, a in zip(out[c]["med"], out["alone"]["med"]))
        rows.append(f"| {c} | {med:.0f} ({np.percentile(rts, 90):.0f}) | {paired:.2f} | "
                    f"{statistics.median(out[c]['ups']):.1f} | {1000 * statistics.median(out[c]['cpu']):.1f} | "
                    f"{1000 * statistics.median(out[c]['job']):.1f} | {len(rts)} |")
    md = f"""## Studio: a second idle tab during a drag

`benchmarks/bench_studio_tabs.py` — {machine()}; load (1-min average) {min(loads):.1f}–{max(loads):.1f}
during the drags (the machine was shared). {label} ({seq.n_vertices} vertices, {T} frames), default
solver options; a websocket tab drags the gizmo at viser's maximum pose rate (50 ms) at keyframe {k},
{RUNS} interleaved rounds of {SECONDS:g} s per case. *Round trip* = pose sent → next mesh update
received by the dragging tab; *ratio* = median over the rounds of the round's median / that
round's median alone (paired, same run); *CPU* = the studio process's CPU time per pose sent;
*worker CPU* = the worker thread's CPU time per pose job (solve + redraw of every tab), median.

| case | round trip median (p90) ms | ratio | updates/s | CPU ms per pose | worker CPU ms per job | poses |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Each tab has its own scene: a drag pose redraws the dragging tab and the tabs that show the
dragged frame; a tab at another frame is sent nothing per pose (`tests/studio/test_tabs.py` counts
the messages). On this shared machine the round trips are dominated by the other sessions' load:
the *alone* rounds' medians alone ranged {1000 * min(out["alone"]["med"]):.0f}–{1000 * max(out["alone"]["med"]):.0f} ms, so the
studio's own cost per pose is the *worker CPU* column.
"""
    print(md)
    write_section("studio-tabs", md)


if __name__ == "__main__":
    main()
