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

Where the page's time goes, in the same run: the page's animation frames during each drag and
the CPU our Chromium's processes used (GPU process, where SwiftShader draws, and renderer); the
page's frame rate with the same mesh traffic and no solves, with the studio's scene and with
nothing drawn; a bare WebGL2 page of the canvas' size (no viser) as the browser's floor; and the
status texts the page shows while Propagate runs.  The window is 1280x720 at device pixel ratio 1
(``VIEWPORT``, ``DPR``); ``BENCH_STUDIO_CHROMIUM_ARGS`` adds Chromium flags.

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
DRAG_SECONDS = float(os.environ.get("BENCH_STUDIO_SECONDS", "4"))  # the wire drag
#: the browser drags (each phase): the page sends far fewer poses than the wire client, so longer
BROWSER_SECONDS = float(os.environ.get("BENCH_STUDIO_BROWSER_SECONDS", "15"))
STEP_MS = 16
#: viser's page sends a gizmo pose at most every 50 ms while dragging (its client-side throttle)
CLIENT_THROTTLE_S = 0.050
#: the page: a laptop-sized browser window at device pixel ratio 1 (the 3-D canvas is what the
#: panels leave of it)
VIEWPORT = {"width": 1280, "height": 720}
DPR = 1
#: Chromium's command line beyond the tests' (e.g. '--use-angle=gl-egl' for Mesa's llvmpipe)
EXTRA_ARGS = [a for a in os.environ.get("BENCH_STUDIO_CHROMIUM_ARGS", "").split() if a]
#: the page-capacity probe: the server re-sends the edited mesh this often (a drag's rate) for this long
PUSH_S, PUSH_SECONDS = 0.050, float(os.environ.get("BENCH_STUDIO_PUSH_SECONDS", "8"))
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


#: the page's long tasks (main thread busy > 50 ms), recorded from the start; the page's frames
#: (requestAnimationFrame callbacks while ``__count`` is on); the WebGL context's draw calls (the
#: status / progress texts the page shows: ``browserhelpers.TEXT_WATCH``, added beside it)
LONG_TASKS = """window.__longtasks = [];
new PerformanceObserver((l) => { for (const e of l.getEntries()) window.__longtasks.push(e.duration); })
  .observe({entryTypes: ['longtask']});
window.__frames = 0; window.__count = false;
(function loop() { requestAnimationFrame(() => { if (window.__count) window.__frames++; loop(); }); })();
window.__gls = [];
window.__pw = {on: false, big: 1 << 30, sent: [], recv: [], upload: [], paint: [], pending: false};
(function () {
  const orig = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs) {
    // the benchmark's context attributes (antialias, preserveDrawingBuffer), as a page setting would
    const extra = localStorage.getItem('__bench_gl');
    if (extra && (type === 'webgl2' || type === 'webgl')) attrs = Object.assign({}, attrs || {}, JSON.parse(extra));
    const ctx = orig.call(this, type, attrs);
    if (ctx && (type === 'webgl2' || type === 'webgl') && !ctx.__counted) {
      ctx.__counted = true; const rec = {ctx: ctx, draws: 0, attrs: ctx.getContextAttributes()}; window.__gls.push(rec);
      for (const name of ['drawElements', 'drawArrays', 'drawElementsInstanced', 'drawArraysInstanced']) {
        const f = ctx[name]; if (!f) continue;
        ctx[name] = function (...a) { rec.draws++; return f.apply(this, a); };
      }
      // the mesh's upload (three.js, inside the frame that draws it) and the next animation frame:
      // that frame starts once the one that drew the new mesh has been handed to the compositor
      for (const name of ['bufferData', 'bufferSubData']) {
        const f = ctx[name];
        ctx[name] = function (...a) {
          const pw = window.__pw, d = a[2];
          if (pw.on && d && d.byteLength >= pw.big) {
            pw.upload.push(performance.now());
            if (!pw.pending) { pw.pending = true;
              requestAnimationFrame(() => { pw.pending = false; pw.paint.push(performance.now()); }); }
          }
          return f.apply(this, a);
        };
      }
    }
    return ctx;
  };
  // viser's websocket lives in a worker: the page posts its messages to it and gets the decoded
  // batches back; both ends are timed here, on the page's clock
  const W = window.Worker;
  const big = (m) => m && m.updates && Object.values(m.updates).some((v) => v && v.byteLength >= window.__pw.big);
  window.Worker = function (...args) {
    const w = new W(...args);
    const post = w.postMessage.bind(w);
    w.postMessage = function (d, t) {
      if (window.__pw.on && d && d.type === 'send' && d.message && d.message.type === 'TransformControlsUpdateMessage')
        window.__pw.sent.push(performance.now());
      return t === undefined ? post(d) : post(d, t);
    };
    w.addEventListener('message', (e) => {
      const d = e.data;
      if (window.__pw.on && d && d.type === 'message_batch' && d.messages.some(big)) window.__pw.recv.push(performance.now());
    });
    return w;
  };
  window.Worker.prototype = W.prototype;
})();"""

#: the WebGL context of the 3-D view (the one with the most draw calls): renderer, buffer size, MSAA
GL_INFO = """() => { const c = window.__gls.reduce((a, b) => (b.draws > a.draws ? b : a), window.__gls[0]);
  if (!c) return null; const gl = c.ctx; const e = gl.getExtension('WEBGL_debug_renderer_info');
  return {renderer: e ? gl.getParameter(e.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER),
          width: gl.drawingBufferWidth, height: gl.drawingBufferHeight, samples: gl.getParameter(gl.SAMPLES),
          dpr: window.devicePixelRatio, antialias: !!c.attrs.antialias,
          preserveDrawingBuffer: !!c.attrs.preserveDrawingBuffer}; }"""

_HZ = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def chromium_cpu() -> dict[str, float]:
    """CPU seconds so far of every Chromium process on the machine, keyed ``"<pid> <type>"`` (type
    ``gpu-process``, ``renderer``, ``browser``, ...), from /proc.  Other sessions' browsers are in
    it too: :class:`CpuWindow` keeps only our own processes (descendants of this one) present at
    both ends of its window."""
    out: dict[str, float] = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = open(f"/proc/{pid}/cmdline").read().replace("\0", " ").split()
            st = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[-1].split()
        except OSError:
            continue
        if not cmd or "chromium" not in cmd[0]:
            continue
        kind = next((c.split("=", 1)[1] for c in cmd if c.startswith("--type=")), "browser")
        out[f"{pid} {kind}"] = (int(st[11]) + int(st[12])) / _HZ
    return out


def descendants(root: int) -> set[str]:
    """Process ids under ``root`` (this benchmark's own Chromium, not other sessions')."""
    kids: dict[str, list[str]] = {}
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                ppid = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[-1].split()[1]
            except OSError:
                continue
            kids.setdefault(ppid, []).append(pid)
    out, todo = set(), [str(root)]
    while todo:
        p = todo.pop()
        for c in kids.get(p, []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


class CpuWindow:
    """CPU seconds our Chromium's processes used between :meth:`start` and :meth:`stop`, by type."""

    def start(self):
        self.mine = descendants(os.getpid())
        self.t0, self.c0 = time.perf_counter(), chromium_cpu()
        return self

    def stop(self) -> dict[str, float]:
        c1, wall = chromium_cpu(), time.perf_counter() - self.t0
        by: dict[str, float] = {"wall": wall}
        for key, t in c1.items():
            pid, kind = key.split(" ", 1)
            if pid in self.mine and key in self.c0:
                by[kind] = by.get(kind, 0.0) + t - self.c0[key]
        return by


def page_clock(page, on: bool, big: int = 0) -> dict | None:
    """Start (``on``) or stop and read the page-side timestamps of :data:`LONG_TASKS`' ``__pw``: gizmo
    events posted to viser's websocket worker, mesh messages (a typed array of ``big`` bytes or more)
    it handed back, the mesh's WebGL uploads and the animation frame after each (*painted*)."""
    if on:
        page.evaluate(f"() => {{ Object.assign(window.__pw, {{on: true, big: {int(big)}, sent: [], recv: [], "
                      f"upload: [], paint: []}}); }}")
        return None
    return page.evaluate("() => { const p = window.__pw; p.on = false; "
                         "return {sent: p.sent, recv: p.recv, upload: p.upload, paint: p.paint}; }")


def page_round_trips(pc: dict) -> dict:
    """Per gizmo event the page sent: ms to the first mesh message the page got after it
    (``recv``) and to the animation frame after the upload of that mesh (``paint``); painted
    updates per second (paints from the first event to the last paint)."""
    sent, recv, paint = (np.asarray(pc[k], float) for k in ("sent", "recv", "paint"))
    out_r, out_p = [], []
    for t in sent:
        i = np.searchsorted(recv, t)
        if i < recv.size:
            out_r.append(recv[i] - t)
            j = np.searchsorted(paint, recv[i])
            if j < paint.size:
                out_p.append(paint[j] - t)
    span = (paint[-1] - sent[0]) / 1000 if sent.size and paint.size and paint[-1] > sent[0] else 0.0
    ups = float(np.sum(paint >= sent[0]) / span) if span > 0 else 0.0
    return {"recv_ms": out_r, "paint_ms": out_p, "painted_ups": ups, "n_paint": int(paint.size)}


def page_frames(page, on: bool) -> int:
    return int(page.evaluate(f"() => {{ const n = window.__frames; window.__count = {str(on).lower()}; "
                             f"window.__frames = 0; return n; }}"))


def page_capacity(page, studio, seconds: float, upload: bool = True) -> dict:
    """The page's own frame rate and cost with nothing else changing: the server re-sends the edited
    mesh (same positions, nudged) every PUSH_S, as a drag does, without any solve; the page's frames
    and our Chromium's CPU are counted over ``seconds``."""
    m = studio.view.m_edited
    V0 = np.asarray(m.vertices, np.float32).copy()
    g = studio.view.m_ground
    g0 = tuple(g.position)
    page_frames(page, True)
    page_clock(page, True, 12 * V0.shape[0])
    cpu = CpuWindow().start()
    t_end, k = time.perf_counter() + seconds, 0
    while time.perf_counter() < t_end:
        k += 1
        if upload:
            m.vertices = V0 + np.float32(1e-6 * (k % 5))
        else:  # a redraw of the same scene: the ground nudged by a hair, the mesh not sent again
            g.position = (g0[0], g0[1] + 1e-7 * (k % 5), g0[2])
        time.sleep(PUSH_S)
    frames = page_frames(page, False)
    c = cpu.stop()
    pc = page_clock(page, False)
    m.vertices = V0
    g.position = g0
    # per upload: ms to the animation frame after it (the frame that drew it has been handed on)
    up, pa = np.asarray(pc["upload"]), np.asarray(pc["paint"])
    lag = [float(pa[i] - t) for t in up for i in [np.searchsorted(pa, t)] if i < pa.size]
    return {"frames": frames, "fps": frames / c["wall"], "pushes": k, "cpu": c, "upload_to_paint_ms": lag}


#: (name, WebGL context attributes forced on the page) of the context-settings rows
GL_VARIANTS = [("default", {}), ("antialias forced on (viser's own setting)", {"antialias": True}),
               ("antialias forced off", {"antialias": False}),
               ("antialias off, no preserveDrawingBuffer", {"antialias": False, "preserveDrawingBuffer": False})]


def reload_with(page, studio, attrs: dict, timeout: float = 120.0) -> None:
    """Reload the page with these WebGL context attributes forced (:data:`LONG_TASKS`), until the
    studio's only tab is the new one and its scene is drawn."""
    import json

    before = set(studio.server.get_clients())
    page.evaluate(f"() => localStorage.setItem('__bench_gl', {json.dumps(json.dumps(attrs))})")
    page.reload()
    page.get_by_role("button", name="Create handle", exact=True).wait_for(timeout=timeout * 1000)
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        ids = set(studio.server.get_clients())
        v = studio.view
        if ids and not ids & before and v is not None and v.tab.key in ids and len(studio.tabs) == 1:
            break
        time.sleep(0.05)
    else:
        raise TimeoutError("the reloaded tab did not take over")
    wait_scene(page, None)


def wait_scene(page, wire, timeout: float = 120.0) -> None:
    """Until the page has received the mesh and rendered a few frames."""
    page.wait_for_function("() => document.querySelector('canvas[data-engine]') !== null", timeout=timeout * 1000)
    page.wait_for_timeout(1500)


#: the floor of this machine's headless Chromium: a bare WebGL2 page the size of the studio's 3-D view
#: (antialiased, as three.js asks) that clears and draws one triangle every animation frame
BARE_WEBGL = """<!doctype html><body style="margin:0"><canvas id=c width=%d height=%d></canvas><script>
const gl = document.getElementById('c').getContext('webgl2', {antialias: %s});
const vs = gl.createShader(gl.VERTEX_SHADER); gl.shaderSource(vs, `#version 300 es
in vec2 p; void main() { gl_Position = vec4(p, 0.0, 1.0); }`); gl.compileShader(vs);
const fs = gl.createShader(gl.FRAGMENT_SHADER); gl.shaderSource(fs, `#version 300 es
precision mediump float; out vec4 c; void main() { c = vec4(0.6, 0.7, 0.9, 1.0); }`); gl.compileShader(fs);
const pr = gl.createProgram(); gl.attachShader(pr, vs); gl.attachShader(pr, fs); gl.linkProgram(pr); gl.useProgram(pr);
gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-0.5, -0.5, 0.5, -0.5, 0.0, 0.5]), gl.STATIC_DRAW);
gl.enableVertexAttribArray(0); gl.vertexAttribPointer(0, 2, gl.FLOAT, false, 0, 0);
(function draw() { requestAnimationFrame(() => { gl.clearColor(1, 1, 1, 1);
  gl.clear(gl.COLOR_BUFFER_BIT); gl.drawArrays(gl.TRIANGLES, 0, 3); draw(); }); })();
</script></body>"""


def bare_webgl(page, width: int, height: int, seconds: float, antialias: bool = True) -> dict:
    """Frames per second of :data:`BARE_WEBGL`, loaded in ``page`` (the studio's tab, at the end: a
    second tab could be treated as a background one)."""
    from urllib.parse import quote

    # a new document (the studio's scripts gone); the init script counts its animation frames
    page.goto("data:text/html," + quote(BARE_WEBGL % (width, height, str(antialias).lower())))
    page.wait_for_timeout(1000)
    page_frames(page, True)
    cpu = CpuWindow().start()
    page.wait_for_timeout(int(1000 * seconds))
    frames = page_frames(page, False)
    c = cpu.stop()
    return {"frames": frames, "fps": frames / c["wall"], "cpu": c}


def browser_propagate(page, studio) -> dict:
    """Propagate, watched from the page: every distinct status text (``propagate: …``) and progress
    bar value the page shows while it runs, with when it appeared (seconds after the press)."""
    page.evaluate("() => window.__watch('propagate')")
    t0 = time.perf_counter()
    page_t0 = float(page.evaluate("() => performance.now()"))
    studio.post("propagate")
    assert studio.wait_idle(600), studio.errors
    wall = time.perf_counter() - t0
    time.sleep(1.0)  # the last texts reach the page
    texts = page.evaluate("() => { window.__unwatch(); return window.__texts; }")
    shown = [((t - page_t0) / 1000, x) for t, x in texts if t >= page_t0]
    status = [(t, x) for t, x in shown if x.startswith("propagate:")]
    bars = [(t, x) for t, x in shown if x.startswith("bar ")]
    during = [t for t, _ in status if t <= wall]
    gaps = np.diff([0.0] + during + [wall]) if during else np.array([wall])
    # the library's own steps: a text whose only change is the seconds of a step that lasts
    # ("propagate: report — 3 s") is the same step
    steps, seen = [], set()
    for t, x in status:
        key = x.split(" — ")[0]
        if t <= wall and key not in seen:
            seen.add(key)
            steps.append((t, key))
    sgaps = np.diff([0.0] + [t for t, _ in steps] + [wall]) if steps else np.array([wall])
    worst = int(np.argmax(sgaps))
    return {"wall": wall, "status": status, "bars": bars, "n_status_during": len(during),
            "n_bars": len(bars), "first_s": min(during) if during else float("nan"),
            "longest_gap_s": float(gaps.max()), "n_steps": len(steps), "longest_step_gap_s": float(sgaps.max()),
            "longest_step": steps[worst - 1][1] if 0 < worst <= len(steps) else "(before the first)",
            "stages": sorted({k.split(":", 1)[1].strip().split(" ")[0] for _, k in steps})}


def bench_one(label, seq, pw, tmp: Path) -> dict:
    from browserhelpers import CHROMIUM_ARGS, TEXT_WATCH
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
            str(tmp / f"profile-{seq.n_vertices}"), executable_path=CHROMIUM, headless=True,
            args=CHROMIUM_ARGS + EXTRA_ARGS, viewport=VIEWPORT, device_scale_factor=DPR)
        try:
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            wire = Wire(seq.n_vertices)
            page.on("websocket", wire.attach)
            page.add_init_script(LONG_TASKS)
            page.add_init_script(TEXT_WATCH)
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
                page_frames(page, True)
                page_clock(page, True, 12 * seq.n_vertices)
                cpu = CpuWindow().start()
                blocked = drag(page, studio, x, y, BROWSER_SECONDS)
                c = cpu.stop()
                frames = page_frames(page, False)
                studio.wait_idle(120)
                time.sleep(0.5)  # the last mesh is drawn
                pc = page_round_trips(page_clock(page, False))
                busy = sum(page.evaluate("() => window.__longtasks"))
                studio.wait_idle(120)
                time.sleep(0.3)
                wire.on = False
                rts, ups, first = wire.round_trips()
                res[phase] = {"rts": rts, "ups": ups, "first": first, "events": len(wire.sent),
                              "updates": len(wire.recv), "solves": [x for _, x in solves],
                              "blocked": blocked, "busy": busy / 1000 / BROWSER_SECONDS,
                              "frames": frames, "cpu": c, "page": pc}
            res["gl"] = page.evaluate(GL_INFO)
            # the page alone: the same mesh traffic without solves, with the studio's scene and with
            # nothing drawn (meshes, markers and gizmo hidden), side by side
            res["capacity"] = page_capacity(page, studio, PUSH_SECONDS)
            v = studio.view
            hidden = [h for h in (v.m_edited, v.m_ground, v.h_points, v.gizmo) if h is not None and h.visible]
            for h in hidden:
                h.visible = False
            res["capacity_empty"] = page_capacity(page, studio, PUSH_SECONDS)
            for h in hidden:
                h.visible = True
            # the scene redrawn without a new mesh (no upload): what drawing it costs alone
            res["capacity_static"] = page_capacity(page, studio, PUSH_SECONDS, upload=False)
            # a quarter of the pixels (half the window each way): fill rate or vertices?
            page.set_viewport_size({"width": VIEWPORT["width"] // 2, "height": VIEWPORT["height"] // 2})
            page.wait_for_timeout(1500)
            res["gl_small"] = page.evaluate(GL_INFO)
            res["capacity_small"] = page_capacity(page, studio, PUSH_SECONDS)
            page.set_viewport_size(VIEWPORT)
            page.wait_for_timeout(1500)
            res["propagate"] = browser_propagate(page, studio)
            studio.post("play", on=False)
            studio.post("frame", frame=k2)
            assert studio.wait_idle(120), studio.errors
            # WebGL context settings the page could ask for: a fresh tab each (reloaded), the default
            # first; three.js asks for antialias, viser for preserveDrawingBuffer
            res["attrs"] = {}
            for key, attrs in GL_VARIANTS:
                reload_with(page, studio, attrs)
                res["attrs"][key] = {"gl": page.evaluate(GL_INFO), "cap": page_capacity(page, studio, PUSH_SECONDS)}
            gl = res["gl"] or {"width": VIEWPORT["width"], "height": VIEWPORT["height"]}
            res["bare"] = bare_webgl(page, gl["width"], gl["height"], PUSH_SECONDS)
            res["bare_noaa"] = bare_webgl(page, gl["width"], gl["height"], PUSH_SECONDS, antialias=False)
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
            r["load"] = os.getloadavg()[0]
            results.append(r)
            print(label, {k: (v if not isinstance(v, dict) else {kk: vv for kk, vv in v.items()
                                                                 if kk not in ('rts', 'solves', 'blocked', 'answered')})
                          for k, v in r.items()}, flush=True)
    load1 = os.getloadavg()
    out = Path(os.environ.get("BENCH_STUDIO_JSON", "")) if os.environ.get("BENCH_STUDIO_JSON") else None
    if out is not None:
        import json

        out.write_text(json.dumps(results, default=float))
    md = report(results, load0, load1)
    print(md)
    write_section("studio", md)


def report(results: list[dict], load0, load1) -> str:
    def ms(xs, q):
        return 1000 * float(np.percentile(xs, q)) if xs else float("nan")

    def cores(c: dict) -> float:
        return sum(v for k, v in c.items() if k != "wall") / c["wall"]

    rows, wrows, prows, grows = [], [], [], []
    paint_rows, render_rows, attr_rows = [], [], []
    for r in results:
        f, nw, w = r["first"], r["new"], r["wire"]
        rts = f["rts"] + nw["rts"][1:]  # every event but the new keyframe's first solve
        solves = f["solves"] + nw["solves"]
        blocked = f["blocked"] + nw["blocked"]
        name = r["label"].split(" (")[0]
        fps = (f["frames"] + nw["frames"]) / (f["cpu"]["wall"] + nw["cpu"]["wall"])
        prt = f["page"]["recv_ms"] + nw["page"]["recv_ms"][1:]
        ppt = f["page"]["paint_ms"] + nw["page"]["paint_ms"][1:]
        pups = statistics.median([f["page"]["painted_ups"], nw["page"]["painted_ups"]])
        def pms(xs, q):
            return float(np.percentile(xs, q)) if xs else float("nan")
        first_paint = nw["page"]["paint_ms"][0] if nw["page"]["paint_ms"] else float("nan")
        paint_rows.append(
            f"| {name} | {r['n']} | {ms(rts, 50):.0f} ({ms(rts, 90):.0f}) | {pms(prt, 50):.0f} ({pms(prt, 90):.0f}) | "
            f"{pms(ppt, 50):.0f} ({pms(ppt, 90):.0f}) | "
            f"{statistics.median([f['ups'], nw['ups']]):.1f} | {pups:.1f} | {f['events'] + nw['events']} | "
            f"{first_paint:.0f} | {r['load']:.0f} |")
        def cap_cells(c):
            gms = 1000 * c["cpu"].get("gpu-process", 0.0) / max(c["frames"], 1)
            rms = 1000 * c["cpu"].get("renderer", 0.0) / max(c["frames"], 1)
            return f"{c['fps']:.1f} / {gms:.0f} / {rms:.0f}"
        lag = r["capacity"]["upload_to_paint_ms"]
        srow = [cap_cells(r[k]) for k in ("capacity", "capacity_static", "capacity_empty", "capacity_small")]
        small = r.get("gl_small") or {}
        render_rows.append(
            f"| {name} | {r['n']} | " + " | ".join(srow) +
            f" | {small.get('width')}×{small.get('height')} | {pms(lag, 50):.0f} ({pms(lag, 90):.0f}) | {r['load']:.0f} |")
        attr_rows.append(f"| {name} | " + " | ".join(cap_cells(v["cap"]) for v in r["attrs"].values()) + " |")
        rows.append(
            f"| {name} | {r['n']} | {ms(rts, 50):.0f} ({ms(rts, 90):.0f}) | "
            f"{statistics.median([f['ups'], nw['ups']]):.1f} | {f['events'] + nw['events']} | "
            f"{fps:.1f} | {ms(blocked, 50):.0f} | {100 * statistics.median([f['busy'], nw['busy']]):.0f} % | "
            f"{statistics.median([cores(f['cpu']), cores(nw['cpu'])]):.2f} | "
            f"{1000 * f['first']:.0f} | {1000 * nw['first']:.0f} | {ms(solves, 50):.0f} ({ms(solves, 90):.0f}) | "
            f"{r['build_s']:.1f} |")
        wrows.append(
            f"| {name} | {r['n']} | {ms(w['rts'], 50):.0f} ({ms(w['rts'], 90):.0f}) | "
            f"{ms(w['answered'], 50):.0f} ({ms(w['answered'], 90):.0f}) | {w['ups']:.1f} | "
            f"{w['events']} | {len(w['answered'])} | {ms(w['solves'], 50):.0f} ({ms(w['solves'], 90):.0f}) | "
            f"{ms(r['release'], 50):.0f} |")
        cap, emp, bare, bare2 = r["capacity"], r["capacity_empty"], r["bare"], r["bare_noaa"]
        gpu_ms = 1000 * cap["cpu"].get("gpu-process", 0.0) / max(cap["frames"], 1)
        gpu_ms_e = 1000 * emp["cpu"].get("gpu-process", 0.0) / max(emp["frames"], 1)
        grows.append(
            f"| {name} | {cap['fps']:.1f} | {emp['fps']:.1f} | {bare['fps']:.1f} | {bare2['fps']:.1f} | "
            f"{cores(cap['cpu']):.2f} / {cores(emp['cpu']):.2f} / {cores(bare['cpu']):.2f} | "
            f"{gpu_ms:.0f} / {gpu_ms_e:.0f} | {r['load']:.0f} |")
        pr = r["propagate"]
        texts = [x for _, x in pr["status"]]
        prows.append(
            f"| {name} | {pr['wall']:.1f} | {pr['n_status_during']} | {pr['first_s']:.1f} | {pr['longest_gap_s']:.1f} | "
            f"{pr['n_steps']} | {pr['longest_step_gap_s']:.1f} ({md_cell(pr['longest_step'])}) | {pr['n_bars']} | "
            f"{md_cell(texts[0]) if texts else '–'} … {md_cell(texts[-1]) if texts else '–'} |")
    gl = next((r["gl"] for r in results if r.get("gl")), None) or {}
    variants = [f"{k} ({'antialias' if v['gl'] and v['gl'].get('antialias') else 'single-sampled'})"
                for k, v in results[0]["attrs"].items()] if results else []
    gl_text = (f"`{gl.get('renderer', '?')}`, a {gl.get('width')}×{gl.get('height')} drawing buffer "
               f"(the 3-D view of a {VIEWPORT['width']}×{VIEWPORT['height']} window at device pixel ratio "
               f"{gl.get('dpr', DPR):g}) with {gl.get('samples')}× multisampling")
    from browserhelpers import CHROMIUM_ARGS

    args = " ".join(CHROMIUM_ARGS + EXTRA_ARGS)
    return f"""## Studio: round trips while dragging

The studio is started on each sequence with two sphere handles (6 % of the diagonal, top and
bottom); the top one's gizmo is dragged up and down continuously. Round trip = a gizmo pose sent →
the first mesh update received after it. *Library solve* = the keyframe solve inside the studio's
drag job for each pose (`Editor.solve_keyframe`, warm ALS iterations within the 40 ms budget, no
fold repair; measured in the same run), the peer: the studio cannot answer faster. {machine()};
load average {load0[0]:.1f} before and {load1[0]:.1f} after (other jobs share the 2 cores, so every
time is an upper bound).

**Wire** — a websocket client speaking viser's protocol sends a pose every
{1000 * CLIENT_THROTTLE_S:.0f} ms for {DRAG_SECONDS:g} s, the fastest viser's page ever sends them (its drag
messages are throttled to 50 ms), rising steadily, at a keyframe already made. *Round trip* as
above (to the next mesh update); *pose to its answer* = a pose sent → the end of the drag job that
solved that very pose (its mesh update leaves then; poses that arrive while a solve runs are
coalesced, only the latest is solved); *release* = the canonical keyframe solve on release.

| sequence | vertices | round trip median (p90) ms | pose to its answer median (p90) ms | updates/s | poses sent | poses solved | library solve median (p90) ms | release ms |
|---|---|---|---|---|---|---|---|---|
{chr(10).join(wrows)}

**Browser** — headless Chromium (Playwright, `/usr/bin/chromium {args}`), WebGL on
{gl_text}, drags the gizmo's up arrow with the real mouse, one move every {STEP_MS} ms for
{BROWSER_SECONDS:g} s, at a first keyframe (a third into the sequence) and at a new one (two
thirds), in the same run as the wire rows. *page frames/s* = the page's animation frames during
the drag; *mouse.move waits* = how long each move waited for the page to take it (Chromium hands
a move to the page at its next frame); *page busy* = the page's long tasks (main thread busy
> 50 ms) over the drag; *Chromium cores* = CPU seconds of the benchmark's Chromium (all its
processes) per second of the drag.

| sequence | vertices | round trip median (p90) ms | updates/s | poses sent | page frames/s | mouse.move waits median ms | page busy | Chromium cores | first drag ms | new keyframe's first ms | library solve median (p90) ms | solver build s |
|---|---|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}

**Received and painted** — the same drags timed on the page's own clock (an init script wraps viser's
websocket worker and the page's WebGL context): *received* = the gizmo event posted to viser's
websocket worker → the first decoded mesh message the worker hands back; *painted* = the same event →
the first animation frame after the upload of that mesh to WebGL (the frame that drew it has been
handed to the compositor: requestAnimationFrame after the update); *painted updates/s* = such frames
per second of the drag. The new keyframe's first event is left out of the medians and shown apart.

| sequence | vertices | round trip (the issue's: sent → mesh frame received, Playwright) median (p90) ms | received on the page median (p90) ms | painted median (p90) ms | updates/s received | updates/s painted | events sent | new keyframe's first, painted ms | load |
|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(paint_rows)}

**What a frame costs SwiftShader** — the page alone (no solve), the server sending what a drag sends
every {1000 * PUSH_S:.0f} ms for {PUSH_SECONDS:g} s; each cell *page frames/s / GPU-process CPU ms per frame /
renderer (the page's own process: JavaScript, three.js) CPU ms per frame*:
the studio's scene with a new mesh each time (a drag's traffic: upload + draw); the same scene redrawn
with no new mesh (the ground nudged by 1e-7: draw only); everything hidden; the scene with a new mesh
in a window of half the width and height (a quarter of the pixels). *upload → painted* = each mesh
upload to the next animation frame, with the scene at full size.

| sequence | vertices | scene, new mesh | scene, same mesh | nothing drawn | scene, new mesh, ¼ pixels | ¼ canvas | upload → painted median (p90) ms | load |
|---|---|---|---|---|---|---|---|---|
{chr(10).join(render_rows)}

WebGL context settings (a fresh tab each, reloaded with the attributes forced on the page; three.js
asks for `antialias`, viser for `preserveDrawingBuffer`; the studio's page script,
`meshseq.studio.page`, turns `antialias` off in software GL); cells as above, scene with a new mesh,
in brackets what the context had:

| sequence | {" | ".join(variants)} |
|---|{"---|" * len(variants)}
{chr(10).join(attr_rows)}

**The page alone** — what the page can draw, without any solve: the server re-sends the edited
mesh's positions every {1000 * PUSH_S:.0f} ms (a drag's traffic) for {PUSH_SECONDS:g} s, with the studio's
scene shown and with everything hidden (meshes, markers, gizmo: each frame draws almost nothing),
and beside them a bare WebGL2 page of the same canvas size (a clear and one triangle per animation
frame, no viser; antialiased as three.js asks, and without multisampling): the floor of this
browser on this machine at this load. *GPU
process ms per frame* = the CPU of Chromium's GPU process (SwiftShader draws and composites there)
per page frame.

| sequence | page frames/s, studio scene | page frames/s, nothing drawn | bare WebGL frames/s | bare WebGL, no multisampling | Chromium cores (scene / nothing / bare) | GPU process CPU ms per frame (scene / nothing) | load |
|---|---|---|---|---|---|---|---|
{chr(10).join(grows)}

**Progress in the browser** — Propagate pressed (both keyframes), and every distinct status text
(`propagate: …`) and progress-bar value the page showed recorded by a MutationObserver in the
page: *texts* = distinct status texts that appeared before the propagation ended, *first* = when
the first appeared (s after the press), *longest gap* = the longest time the page showed no new
text; *library steps* = distinct steps the library reported (keyframes, handle paths, rotations,
each chunk of frames, refinement, fold check and repair, report), a text that changes only by the
seconds of a step that lasts (`propagate: report — 3 s`) counted once, and the longest time
between two of them (the step that took it).

| sequence | propagate s | status texts seen while it ran | first s | longest gap s | library steps seen | longest gap between steps s (step) | bar values seen | first … last text |
|---|---|---|---|---|---|---|---|---|
{chr(10).join(prows)}

Goals: median ≤ 50 ms and ≥ 15 updates/s at 10k, ≤ 150 ms at 42k; first drag ≤ 300 ms once the
solver is ready; a new keyframe's first solve ≤ 1 s at 10k. The solver is built in the
background when the handles are made (column *solver build*, handles to ready, including the
sequence's root frames and the kernels' warm-up); a drag during the build keeps its target and is
solved when the build ends.
"""


def md_cell(text: str) -> str:
    return "`" + text.replace("|", "/").replace("`", "'") + "`"


if __name__ == "__main__":
    main()
