"""Studio: browser round trips while dragging a handle's gizmo, in headless Chromium.

For the horse gallop (8431 vertices), the crane (10002) and the elephant gallop (42321) on
``../shared/data``: the studio is started with two sphere handles (top and bottom of the
shape), Chromium (Debian ``/usr/bin/chromium``, Playwright) opens it, finds the gizmo's up
arrow on screen and drags it with the real mouse, continuously (one pointer move every
16 ms, up and down, for a few seconds), at one keyframe and then at a new one.

Playwright records every websocket frame: a *round trip* is the time from a gizmo update the
page sends to the first mesh update (a frame carrying the edited mesh's new positions) the
page receives after it; *updates/s* counts mesh updates during the drag.  The server side
records, per solve, what the library's keyframe solve took (``EditSession.last_solve_seconds``),
so the round trip can be split into the library solve and the rest (scene update, transport,
event loop).  The peer is the library solve itself: the studio cannot answer faster than it.

Goals (issue #16): median <= 50 ms and >= 15 updates/s at 10k, <= 150 ms at 42k, first drag
<= 300 ms once the solver is ready, a new keyframe's first solve <= 1 s at 10k.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _report import DATA, machine, write_section

CHROMIUM = "/usr/bin/chromium"
DRAG_SECONDS = float(os.environ.get("BENCH_STUDIO_SECONDS", "4"))
STEP_MS = 16
#: viser's page sends a gizmo pose at most every 50 ms while dragging (its client-side throttle)
CLIENT_THROTTLE_S = 0.050
#: datasets to run (a comma-separated subset of "horse,crane,elephant"); all by default
SETS = os.environ.get("BENCH_STUDIO_SETS", "horse,crane,elephant").split(",")


def datasets():
    from meshseq import load

    out = []
    horse = DATA / "horse_gallop" / "obj"
    if horse.is_dir() and "horse" in SETS:
        out.append(("horse gallop (Sumner & Popović 2004)", load(horse)))
    crane = DATA / "crane"
    if (crane / "crane.pc2").exists() and "crane" in SETS:
        out.append(("crane (Vlasic et al. 2008)", load(crane / "crane.pc2", faces=crane / "crane.obj")))
    ele = DATA / "elephant_gallop" / "elephant_gallop.npz"
    if ele.exists() and "elephant" in SETS:
        out.append(("elephant gallop (Sumner & Popović 2004)", load(ele)))
    return out


class Wire:
    """Timestamps of the page's websocket frames: gizmo updates sent, mesh updates received."""

    def __init__(self, n_vertices: int):
        self.mesh_bytes = 12 * n_vertices
        self.sent: list[float] = []
        self.recv: list[float] = []
        self.lock = threading.Lock()
        self.on = False

    def attach(self, ws) -> None:
        ws.on("framesent", self._sent)
        ws.on("framereceived", self._recv)

    def _sent(self, payload) -> None:
        if self.on and isinstance(payload, (bytes, bytearray)) and b"TransformControlsUpdate" in payload:
            with self.lock:
                self.sent.append(time.perf_counter())

    def _recv(self, payload) -> None:
        if self.on and isinstance(payload, (bytes, bytearray)) and len(payload) >= self.mesh_bytes:
            with self.lock:
                self.recv.append(time.perf_counter())

    def reset(self) -> None:
        with self.lock:
            self.sent, self.recv = [], []

    def round_trips(self) -> tuple[list[float], float, float]:
        """(per sent event: seconds to the next mesh update, updates per second, first round trip)."""
        with self.lock:
            sent, recv = list(self.sent), np.asarray(self.recv)
        rts = []
        for t in sent:
            i = np.searchsorted(recv, t)
            if i < recv.size:
                rts.append(float(recv[i] - t))
        span = (recv[-1] - sent[0]) if sent and recv.size else 0.0
        ups = float(np.sum(recv >= sent[0]) / span) if span > 0 else 0.0
        return rts, ups, (rts[0] if rts else float("nan"))


def wire_drag(studio, seconds: float, n_vertices: int, lift: float, name: str, frame: int) -> dict:
    """The studio's own capacity, without a page: a websocket client speaking viser's protocol
    (token in the URL; a tab of its own, on handle ``name`` at ``frame``) drags the gizmo at the
    fastest rate viser's page sends poses (one every CLIENT_THROTTLE_S), up by ``lift``; per pose
    sent, the time to the next mesh update."""
    from _wiretab import WireTab

    with WireTab(studio, n_vertices) as tab:
        tab.look_at(name, frame)
        return tab.drag(seconds, lift)


def answered(w: dict, jobs: list[tuple[float, float]], base: float) -> list[float]:
    """Per pose the studio solved (coalescing skips the others): the pose sent -> its job's end (its
    mesh update leaves then), matched by the pose's height (``base`` + translate y of the job)."""
    H = np.asarray(w["heights"])
    out = []
    for t_end, ty in jobs:
        i = int(np.argmin(np.abs(H - (base + ty))))
        if abs(H[i] - (base + ty)) < 1e-9 * max(1.0, abs(base)) + 1e-9:
            out.append(t_end - w["sent"][i])
    return out


def drag(page, studio, x, y, seconds: float) -> list[float]:
    """Hold the up arrow and move the mouse up and down, one move every STEP_MS; returns how long
    each ``mouse.move`` waited for the page to take the event (Chromium acknowledges an input
    event once the page's main thread has handled it)."""
    page.mouse.move(x, y)
    page.mouse.down()
    t_end = time.perf_counter() + seconds
    k = 0
    blocked = []
    while time.perf_counter() < t_end:
        k += 1
        off = 40 - abs((k % 80) - 40)  # 0..40 px up, then back
        t0 = time.perf_counter()
        page.mouse.move(x, y - 2 - off)
        blocked.append(time.perf_counter() - t0)
        page.wait_for_timeout(STEP_MS)
    page.mouse.up()
    return blocked


#: the page's long tasks (main thread busy > 50 ms), recorded from the start
LONG_TASKS = """window.__longtasks = [];
new PerformanceObserver((l) => { for (const e of l.getEntries()) window.__longtasks.push(e.duration); })
  .observe({entryTypes: ['longtask']});"""


def wait_scene(page, wire, timeout: float = 120.0) -> None:
    """Until the page has received the mesh and rendered a few frames."""
    page.wait_for_function("() => document.querySelector('canvas[data-engine]') !== null", timeout=timeout * 1000)
    page.wait_for_timeout(1500)


def bench_one(label, seq, pw, tmp: Path) -> dict:
    from browserhelpers import CHROMIUM_ARGS
    from studio.test_e2e_browser import find_up_arrow

    from meshseq.studio.app import Studio

    seq = seq.replace(name="bench")
    up = seq.vertices[0] @ np.array([0.0, 1.0, 0.0])
    top, bottom = int(np.argmax(up)), int(np.argmin(up))
    T = seq.n_frames
    k1, k2 = T // 3, (2 * T) // 3
    studio = Studio(seq, port=0, workdir=tmp).start()
    s = studio.session
    solves: list[tuple[float, float]] = []  # (when, library solve seconds) per drag job
    run = studio._worker._fn

    releases: list[float] = []  # the release's canonical keyframe solve, apart from the poses
    poses: list[tuple[float, float]] = []  # (job end, translate y) of every pose job

    def timed(job):
        out = run(job)
        if job[0] == "drag" and s.last_solve_seconds is not None:
            (releases if job[1].get("final") else solves).append((time.perf_counter(), s.last_solve_seconds))
            if not job[1].get("final") and not isinstance(job[1]["translate"], str):
                poses.append((time.perf_counter(), float(np.asarray(job[1]["translate"])[1])))
            s.last_solve_seconds = None
        return out

    studio._worker._fn = timed
    res = {"label": label, "n": seq.n_vertices, "T": T}
    try:
        t0 = time.perf_counter()
        studio.post("region", radius=str(0.06 * seq.diagonal))
        studio.post("create_handle", vertex=str(bottom), name="bottom")
        studio.post("create_handle", vertex=str(top), name="top")
        studio.post("frame", frame=k1)
        assert studio.wait_idle(600) and s.solver_ready, studio.errors
        res["build_s"] = time.perf_counter() - t0
        ctx = pw.chromium.launch_persistent_context(
            str(tmp / f"profile-{seq.n_vertices}"), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 800})
        try:
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            wire = Wire(seq.n_vertices)
            page.on("websocket", wire.attach)
            page.add_init_script(LONG_TASKS)
            page.goto(studio.url)
            page.get_by_role("button", name="Create handle", exact=True).wait_for(timeout=120_000)
            t_wait = time.monotonic()
            while not studio.server.get_clients() and time.monotonic() - t_wait < 60:
                time.sleep(0.05)
            for phase, frame in (("first", k1), ("new", k2)):
                if phase == "new":
                    studio.post("frame", frame=frame)
                    assert studio.wait_idle(120)
                wait_scene(page, wire)
                page.screenshot(path=str(tmp.parent / f"bench_studio_{seq.n_vertices}_{phase}.png"))
                x, y = find_up_arrow(page, studio)
                wire.reset()
                solves.clear()
                wire.on = True
                page.evaluate("() => { window.__longtasks = []; }")
                blocked = drag(page, studio, x, y, DRAG_SECONDS)
                busy = sum(page.evaluate("() => window.__longtasks"))
                studio.wait_idle(120)
                time.sleep(0.3)
                wire.on = False
                rts, ups, first = wire.round_trips()
                res[phase] = {"rts": rts, "ups": ups, "first": first, "events": len(wire.sent),
                              "updates": len(wire.recv), "solves": [x for _, x in solves],
                              "blocked": blocked, "busy": busy / 1000 / DRAG_SECONDS}
        finally:
            ctx.close()
        solves.clear()
        poses.clear()
        name, frame = "top", k2  # where the page's tab dragged last
        base = float(s.original_centroid(name, frame)[1])
        w = wire_drag(studio, DRAG_SECONDS, seq.n_vertices, 0.05 * seq.diagonal, name, frame)
        w["solves"] = [x for _, x in solves]
        w["answered"] = answered(w, list(poses), base)
        del w["sent"], w["heights"]
        res["wire"] = w
        res["release"] = [x for _, x in releases]
        res["errors"] = list(studio.errors)
    finally:
        studio.stop()
    return res


def main() -> None:
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        print(f"skipped: Chromium not found at {CHROMIUM}")
        return
    sets = datasets()
    if not sets:
        print("skipped: ../shared/data is absent")
        return
    load0 = os.getloadavg()
    results = []
    with tempfile.TemporaryDirectory() as d, sync_playwright() as pw:
        for label, seq in sets:
            r = bench_one(label, seq, pw, Path(d))
            results.append(r)
            print(label, {k: (v if not isinstance(v, dict) else {kk: vv for kk, vv in v.items() if kk not in ('rts', 'solves', 'blocked', 'answered')})
                          for k, v in r.items()}, flush=True)
    load1 = os.getloadavg()

    def ms(xs, q):
        return 1000 * float(np.percentile(xs, q)) if xs else float("nan")

    rows, wrows = [], []
    for r in results:
        f, nw, w = r["first"], r["new"], r["wire"]
        rts = f["rts"] + nw["rts"][1:]  # every event but the new keyframe's first solve
        solves = f["solves"] + nw["solves"]
        blocked = f["blocked"] + nw["blocked"]
        name = r["label"].split(" (")[0]
        rows.append(
            f"| {name} | {r['n']} | {ms(rts, 50):.0f} ({ms(rts, 90):.0f}) | "
            f"{statistics.median([f['ups'], nw['ups']]):.1f} | {f['events'] + nw['events']} | "
            f"{ms(blocked, 50):.0f} | {100 * statistics.median([f['busy'], nw['busy']]):.0f} % | "
            f"{1000 * f['first']:.0f} | {1000 * nw['first']:.0f} | {ms(solves, 50):.0f} ({ms(solves, 90):.0f}) | "
            f"{r['build_s']:.1f} |")
        wrows.append(
            f"| {name} | {r['n']} | {ms(w['rts'], 50):.0f} ({ms(w['rts'], 90):.0f}) | "
            f"{ms(w['answered'], 50):.0f} ({ms(w['answered'], 90):.0f}) | {w['ups']:.1f} | "
            f"{w['events']} | {len(w['answered'])} | {ms(w['solves'], 50):.0f} ({ms(w['solves'], 90):.0f}) | "
            f"{ms(r['release'], 50):.0f} |")
    md = f"""## Studio: round trips while dragging

The studio is started on each sequence with two sphere handles (6 % of the diagonal, top and
bottom); the top one's gizmo is dragged up and down continuously for {DRAG_SECONDS:g} s. Round trip =
a gizmo pose sent → the first mesh update received after it. *Library solve* = the keyframe
solve inside the studio's drag job for each pose (`Editor.solve_keyframe`, warm ALS iterations
within the 40 ms budget, no fold repair; measured in the same run), the peer: the studio cannot
answer faster. {machine()}; load average {load0[0]:.1f} before and {load1[0]:.1f} after (other jobs share
the 2 cores, so every time is an upper bound).

**Wire** — a websocket client speaking viser's protocol sends a pose every
{1000 * CLIENT_THROTTLE_S:.0f} ms, the fastest viser's page ever sends them (its drag messages are throttled to
50 ms), rising steadily, at a keyframe already made. *Round trip* as above (to the next mesh
update); *pose to its answer* = a pose sent → the end of the drag job that solved that very pose
(its mesh update leaves then; poses that arrive while a solve runs are coalesced, only the latest
is solved); *release* = the canonical keyframe solve on release.

| sequence | vertices | round trip median (p90) ms | pose to its answer median (p90) ms | updates/s | poses sent | poses solved | library solve median (p90) ms | release ms |
|---|---|---|---|---|---|---|---|---|
{chr(10).join(wrows)}

**Browser** — headless Chromium (Playwright, `/usr/bin/chromium`, software WebGL) drags the
gizmo's up arrow with the real mouse, one move every {STEP_MS} ms, at a first keyframe (a third into
the sequence) and at a new one (two thirds). *mouse.move waits* = how long each move waited for
the page to take it; *page busy* = the page's long tasks (main thread busy > 50 ms) over the drag.

| sequence | vertices | round trip median (p90) ms | updates/s | poses sent | mouse.move waits median ms | page busy | first drag ms | new keyframe's first ms | library solve median (p90) ms | solver build s |
|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Goals: median ≤ 50 ms and ≥ 15 updates/s at 10k, ≤ 150 ms at 42k; first drag ≤ 300 ms once the
solver is ready; a new keyframe's first solve ≤ 1 s at 10k. The solver is built in the
background when the handles are made (column *solver build*, handles to ready, including the
sequence's root frames and the kernels' warm-up); a drag during the build keeps its target and is
solved when the build ends.
"""
    print(md)
    write_section("studio", md)


if __name__ == "__main__":
    main()
