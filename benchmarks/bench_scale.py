"""Peak memory of writing and reading big sequences vs the number of frames (issue 13).

Every case runs in a fresh child process that reports its own peak RSS (``ru_maxrss``), so one
case's memory cannot hide in another's.  The sequence is the built-in walker, subdivided
(``--subdivide``) so that it is big per frame; T varies, the vertex count is fixed.

- **write, streamed**: ``open_example(...)`` through the appending zarr writer (what
  ``meshseq example walker --subdivide K --frames T -o big.zarr`` runs).
- **write, eager (peer)**: what one writes first: build the whole ``(T, n, 3)`` array, make a
  MeshSequence, ``meshseq.save`` it as ``.npz``.
- **read, streamed**: ``meshseq.load(big.zarr)`` and a pass over every chunk (bounding box and mean
  frame), the shape of a per-frame stage.
- **read, eager (peer)**: ``meshseq.load(big.npz)`` and the same pass over the in-memory array.

Flat in T is the goal for the streamed rows.  The machine is shared and loaded: times are
inflated, ratios within the run are what count.

``--dask``: the per-frame stage of the streamed edit (``stream_edit(..., workers=N)``) on a Dask
``LocalCluster`` of 1 and 2 single-threaded worker processes vs the in-process run (numba's threads)
on the same zarr input; the scheduler's overhead per task (no-op tasks) and the bytes a task carries;
the estimate for 1M vertices x 100k frames on 100 workers from the measured per-frame cost.  Its
table is the section "scale-dask".

Usage: ``python benchmarks/bench_scale.py [--subdivide 1] [--frames 250,500,1000] [--no-write-doc]``,
``python benchmarks/bench_scale.py --memory STORE [--frames 250,500,1000,2000] [--limit-gb 4] [--jobs J]``: the
streamed edit of the first T frames of an existing store, peak RSS and CPU s per frame, optionally under
``prlimit --as`` (``--limit-gb``) or in a cgroup v1 memory group (``--cgroup-gb G``: resident memory and page
cache capped by the kernel; root), the children's memory sampled every 2 s into ``<log>.T<T>.mem.tsv`` and
their INFO lines (one per chunk) in ``<log>.T<T>.log``; ``--env KEY=VALUE`` for allocator trials
(section "scale-memory");
``python benchmarks/bench_scale.py --fps STORE [--repeat 3]``: the streamed edit vs the in-memory edit of one store
that fits, interleaved, medians of frames/s and CPU s per frame (section "scale-fps");
``python benchmarks/bench_scale.py --bandwidth [--store S] [--frames 768]``: one single-threaded process
alone vs two at once on pure Python, numpy ``axpy`` over 2 x 256 MB, the per-frame stage's triangular solves
and the per-frame stage itself (no Dask): whether the hardware caps 2 workers (section "scale-bandwidth");
``python benchmarks/bench_scale.py --dask`` (27k vertices, 192 frames in chunks of 16, median of 2: about 3
minutes on a quiet 2-core machine; ``[--subdivide 1] [--frames 192] [--chunk 16] [--repeat 2]``)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, write_section  # noqa: E402

CHILD = r"""
import json, resource, sys, time
import numpy as np
import meshseq
from meshseq.datasets.streamed import open_example
from meshseq.streaming import stream_copy
case, K, T, path, res = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], float(sys.argv[5])
SPEC = {"version": 1, "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}, "hr": {"group": "foot_hr"}},
        "keyframes": [{"frame": int(0.2 * T), "handles": {"head": {"translate": [0, 0.3, 0.1]}}},
                      {"frame": int(0.7 * T), "handles": {"head": {"translate": [0.1, -0.2, 0]}}}]}
t0 = time.perf_counter()
if case == "write_stream":
    stream_copy(open_example("walker", subdivide=K, frames=T, resolution=res), path)
elif case == "edit_stream":
    from meshseq.spec.stream import stream_edit
    stream_edit(path, SPEC, path + ".out.zarr")
elif case == "edit_view":  # the first T frames of an existing store (the memory series: one input, many T)
    import logging
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", stream=sys.stderr)
    from meshseq.spec.stream import stream_edit
    seq = meshseq.load(path)
    from meshseq.spec.stream import eta_line
    def prog(d, t, s):  # per chunk: the rate, this process's CPU seconds and its resident memory
        st = {l.split(":")[0]: int(l.split()[1]) // 1024 for l in open("/proc/self/status") if l.startswith(("VmRSS", "RssAnon", "RssFile"))}
        print(f"T={T} wall={time.perf_counter() - t0:.1f} cpu={time.process_time():.1f} rss={st['VmRSS']} "
              f"anon={st['RssAnon']} file={st['RssFile']} " + eta_line(d, t, s), file=sys.stderr, flush=True)
    rep = stream_edit(seq[:T] if T < seq.n_frames else seq, SPEC, sys.argv[6], progress=prog,
                      **({"chunk_frames": int(sys.argv[7])} if len(sys.argv) > 7 else {}))
    print(json.dumps({"timings": rep["timings"], "moved": rep["moved_vertices"]}), file=sys.stderr)
elif case == "edit_eager_view":  # the in-memory peer: load the frames whole, edit, save (what `meshseq edit` does)
    from meshseq.pipeline import edit
    seq = meshseq.load(path)
    res = edit((seq[:T] if T < seq.n_frames else seq).to_memory(), SPEC)
    print(f"in-memory edit done: wall={time.perf_counter() - t0:.1f} cpu={time.process_time():.1f}", file=sys.stderr, flush=True)
    if len(sys.argv) > 6:
        meshseq.save(res, sys.argv[6])
elif case == "edit_eager":
    from meshseq.pipeline import edit
    seq = meshseq.load(path)
    edit(seq, SPEC)
elif case == "write_eager":
    lazy = open_example("walker", subdivide=K, frames=T, resolution=res)
    Vs = lazy.source.read(0, T)                       # the whole (T, n, 3) float64 array
    meshseq.save(meshseq.MeshSequence(Vs, lazy.faces, fps=lazy.fps, groups=lazy.groups), path)
elif case == "read_stream":
    seq = meshseq.load(path)
    lo, acc = np.full(3, np.inf), np.zeros((seq.n_vertices, 3))
    for a, V in seq.chunks():
        lo = np.minimum(lo, V.min(axis=(0, 1))); acc += V.sum(axis=0)
elif case == "read_eager":
    seq = meshseq.load(path)
    V = seq.vertices
    lo, acc = V.min(axis=(0, 1)), V.sum(axis=0)
dt = time.perf_counter() - t0
hwm = next((int(l.split()[1]) / 1024 for l in open("/proc/self/status") if l.startswith("VmHWM")), float("nan"))
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"rss_mb": ru.ru_maxrss / 1024, "hwm_mb": hwm, "s": dt, "cpu_s": ru.ru_utime + ru.ru_stime}))
"""


def run(case: str, K: int, T: int, path: Path, res: float) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, case, str(K), str(T), str(path), str(res)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{case} T={T} failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


CGROUP_V1 = Path("/sys/fs/cgroup/memory")


def _cgroup(limit_gb: float) -> Path:
    """A cgroup v1 memory group capped at ``limit_gb`` (resident memory *and* page cache charged to it;
    the kernel reclaims the group's page cache first and OOM-kills inside the group when anonymous
    memory alone would pass the cap).  Needs root and a cgroup v1 memory controller."""
    if not (CGROUP_V1 / "memory.limit_in_bytes").exists():
        raise SystemExit(f"--cgroup-gb: expected a cgroup v1 memory controller at {CGROUP_V1}")
    g = CGROUP_V1 / f"meshseq_bench_{os.getpid()}_{int(limit_gb * 1000)}"
    g.mkdir(exist_ok=True)
    (g / "memory.limit_in_bytes").write_text(str(int(limit_gb * 2**30)))
    try:  # no swap on this machine; cap memory+swap too where the kernel accounts it
        (g / "memory.memsw.limit_in_bytes").write_text(str(int(limit_gb * 2**30)))
    except OSError:
        pass
    return g


def _cg_stat(g: Path) -> dict:
    return {k: int(v) for k, v in (l.split() for l in (g / "memory.stat").read_text().splitlines())}


def _proc_mem(pid: int) -> dict:
    """Resident memory of one process (MB) and its CPU seconds, from /proc (0 once it is gone)."""
    out = {}
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith(("VmRSS", "VmHWM", "RssAnon", "RssFile")):
                out[line.split(":")[0]] = int(line.split()[1]) / 1024
        f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        out["cpu_s"] = (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        pass
    return out


def run_logged(case: str, T: int, path: Path, out: Path, log: Path, limit_gb: float | None = None,
               chunk: int | None = None, cgroup_gb: float | None = None, env: dict | None = None) -> dict:
    """One edit case in a child process, its stderr in ``log``: under ``prlimit --as`` when ``limit_gb``;
    in a cgroup v1 memory group capped at ``cgroup_gb`` when given.  Samples of the child's and the group's
    memory every 2 s go to ``log`` with the suffix ``.mem.tsv``; the result carries their peaks."""
    import threading
    import time

    cmd = [sys.executable, "-c", CHILD, case, "0", str(T), str(path), "1", str(out)] + ([str(chunk)] if chunk else [])
    if limit_gb:
        cmd = ["prlimit", f"--as={int(limit_gb * 2**30)}", "--"] + cmd
    g = _cgroup(cgroup_gb) if cgroup_gb else None
    join = (lambda: (g / "cgroup.procs").write_text(str(os.getpid()))) if g else None  # the child, before exec
    peaks = {"cg_rss_mb": 0.0, "cg_cache_mb": 0.0, "cg_usage_mb": 0.0, "anon_mb": 0.0}
    stop = threading.Event()
    with open(log, "a") as err, open(log.with_suffix(".mem.tsv"), "a") as mem:
        err.write(f"$ {' '.join(cmd[:3] + ['...'] + cmd[-5:])}" + (f"  [cgroup {g}, {cgroup_gb:g} GiB]" if g else "") + "\n")
        err.flush()
        mem.write("t_s\tcpu_s\trss_mb\tanon_mb\tfile_mb\tcg_usage_mb\tcg_rss_mb\tcg_cache_mb\tload1\n")
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, preexec_fn=join,
                             env={**os.environ, **(env or {})})

        def sample():
            while not stop.wait(2.0):
                m = _proc_mem(p.pid)
                row = [time.perf_counter() - t0, m.get("cpu_s", 0), m.get("VmRSS", 0), m.get("RssAnon", 0), m.get("RssFile", 0)]
                peaks["anon_mb"] = max(peaks["anon_mb"], m.get("RssAnon", 0))
                if g:
                    st = _cg_stat(g)
                    u = int((g / "memory.usage_in_bytes").read_text()) / 2**20
                    row += [u, st["rss"] / 2**20, st["cache"] / 2**20]
                    peaks["cg_usage_mb"] = max(peaks["cg_usage_mb"], u)
                    peaks["cg_rss_mb"] = max(peaks["cg_rss_mb"], st["rss"] / 2**20)  # anonymous memory of the group
                    peaks["cg_cache_mb"] = max(peaks["cg_cache_mb"], st["cache"] / 2**20)
                else:
                    row += [0, 0, 0]
                mem.write("\t".join(f"{x:.1f}" for x in row) + f"\t{os.getloadavg()[0]:.1f}\n")
                mem.flush()

        th = threading.Thread(target=sample, daemon=True)
        th.start()
        stdout, _ = p.communicate()
        stop.set()
        th.join()
        rc = p.returncode
        if g:
            peaks["cg_max_usage_mb"] = int((g / "memory.max_usage_in_bytes").read_text()) / 2**20
            peaks["cg_failcnt"] = int((g / "memory.failcnt").read_text())
            oom = dict(l.split() for l in (g / "memory.oom_control").read_text().splitlines())
            peaks["cg_oom_kill"] = int(oom.get("oom_kill", 0))
            peaks["cg_limit_mb"] = int((g / "memory.limit_in_bytes").read_text()) / 2**20
            err.write(f"cgroup {g.name}: {json.dumps(peaks)}\n")
            for _ in range(50):  # the group is empty once the child is reaped
                try:
                    g.rmdir()
                    break
                except OSError:
                    time.sleep(0.1)
    subprocess.run(["rm", "-rf", str(out)])
    if rc != 0:
        return {"failed": rc, **peaks}
    return {**json.loads(stdout.strip().splitlines()[-1]), **peaks}


def bench_memory(store: str, Ts: list, limit_gb: float | None, eager: str | None, write_doc: bool, log: Path,
                 chunk: int | None = None, jobs: int = 1, cgroup_gb: float | None = None, env: dict | None = None) -> None:
    """``--memory STORE``: the streamed edit of the first T frames of STORE for each T (peak RSS, frames/s),
    optionally under ``prlimit --as`` and beside an in-memory edit of a smaller store (``--eager``)."""
    import meshseq

    lazy = meshseq.load(store)
    n = lazy.n_vertices
    from concurrent.futures import ThreadPoolExecutor

    outdir = Path(tempfile.mkdtemp(prefix="bench_mem_", dir=Path(store).parent))

    def one(T):
        r = run_logged("edit_view", T, Path(store), outdir / f"o{T}.zarr", log.with_suffix(f".T{T}.log"), limit_gb, chunk,
                       cgroup_gb, env)
        print(T, r, f"load {os.getloadavg()[0]:.1f}", flush=True)
        return T, r

    with ThreadPoolExecutor(max(1, jobs)) as ex:  # concurrent children: peak RSS is per process, times are not
        rows = list(ex.map(one, Ts))
    peer = None
    if eager:
        e = meshseq.load(eager)
        Te = e.n_frames
        rs = run_logged("edit_view", Te, Path(eager), outdir / "se.zarr", log, None, chunk)
        rm = run_logged("edit_eager_view", Te, Path(eager), outdir / "me.zarr", log)
        peer = (e.n_vertices, Te, rs, rm)
        print("peer", peer, flush=True)
    subprocess.run(["rm", "-rf", str(outdir)])
    lim = (f"under `prlimit --as={limit_gb:g}G` (address space, a hard limit)" if limit_gb else
           f"in a cgroup v1 memory group capped at {cgroup_gb:g} GiB (`memory.limit_in_bytes`: resident memory and "
           "the page cache it causes, enforced by the kernel)" if cgroup_gb else "no limit")
    lines = [f"### Streamed edit, {n:,} vertices, {lim} — `benchmarks/bench_scale.py --memory`", "",
             f"`stream_edit` of the first T frames of `{Path(store).name}` (the walker subdivided; default solver, 3 handles, 2 "
             "keyframes at 0.2 T and 0.7 T, zarr to zarr), each T in its own child process; peak RSS = `VmHWM`. "
             f"Load average at the end {os.getloadavg()[0]:.1f} on 2 cores (times inflated by the load)."
             + (f" The {len(Ts)} children ran {jobs} at a time, so their times share the cores." if jobs > 1 else ""), "",
             "| frames | peak RSS MB | cgroup max usage MB | cgroup anon peak MB | s | frames/s | CPU s per frame "
             "| CPU µs per frame per vertex |", "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for T, r in rows:
        cg = (f"{r['cg_max_usage_mb']:.0f} | {r['cg_rss_mb']:.0f}" if "cg_max_usage_mb" in r else "– | –")
        lines.append(f"| {T} | {r['hwm_mb']:.0f} | {cg} | {r['s']:.0f} | {T / r['s']:.2f} | {r['cpu_s'] / T:.3f} | "
                     f"{r['cpu_s'] / T / n * 1e6:.2f} |"
                     if "failed" not in r else f"| {T} | failed (exit {r['failed']}) | {cg} | – | – | – | – |")
    ok = [r for _, r in rows if "failed" not in r]
    if len(ok) > 1:
        lines += ["", f"Peak RSS from T = {rows[0][0]} to {rows[-1][0]}: x{ok[-1]['hwm_mb'] / ok[0]['hwm_mb']:.3f} "
                  f"(max/min over the series x{max(r['hwm_mb'] for r in ok) / min(r['hwm_mb'] for r in ok):.3f}; bar: <= 1.10)."]
    if peer:
        ne, Te, rs, rm = peer
        lines += ["", f"At a size that fits in memory ({ne:,} vertices x {Te} frames, same run, one after the other): "
                  f"streamed {Te / rs['s']:.2f} frames/s, {rs['cpu_s'] / Te:.3f} CPU s per frame ({rs['hwm_mb']:.0f} MB); "
                  f"in memory (`meshseq.edit` on the loaded sequence) {Te / rm['s']:.2f} frames/s, "
                  f"{rm['cpu_s'] / Te:.3f} CPU s per frame ({rm['hwm_mb']:.0f} MB). CPU s include the reading of "
                  "the input and the keyframe solves."]
    md = "\n".join(lines)
    print(md)
    if write_doc:
        write_section(f"scale-memory-{n // 1000}k", md)


def bench_fps(store: str, repeat: int, write_doc: bool, log: Path, env: dict | None = None) -> None:
    """``--fps STORE``: the streamed edit of STORE (``stream_edit``, zarr to zarr) against the in-memory edit
    (``meshseq.edit`` of the loaded sequence, saved to zarr) at a size that fits, each run in its own child,
    interleaved (A B B A ...) ``repeat`` rounds; medians of wall and CPU seconds per frame (whole runs:
    reading, keyframe solves, per-frame stage, writing).  Section "scale-fps"."""
    import statistics

    import meshseq

    lazy = meshseq.load(store)
    n, T = lazy.n_vertices, lazy.n_frames
    outdir = Path(tempfile.mkdtemp(prefix="bench_fps_", dir=Path(store).parent))
    res = {"edit_view": [], "edit_eager_view": []}
    load0 = os.getloadavg()
    for r in range(repeat):
        order = ("edit_view", "edit_eager_view") if r % 2 == 0 else ("edit_eager_view", "edit_view")
        for case in order:
            x = run_logged(case, T, Path(store), outdir / f"{case}{r}.zarr", log, env=env)
            if "failed" in x:
                raise SystemExit(f"--fps: {case} failed (exit {x['failed']}); see {log}")
            res[case].append(x)
            print(case, r, {k: round(x[k], 2) for k in ("s", "cpu_s", "hwm_mb")}, f"load {os.getloadavg()[0]:.1f}", flush=True)
    load1 = os.getloadavg()
    subprocess.run(["rm", "-rf", str(outdir)])
    med = {c: {k: statistics.median(x[k] for x in v) for k in ("s", "cpu_s", "hwm_mb")} for c, v in res.items()}
    st, mm = med["edit_view"], med["edit_eager_view"]
    ratio_w, ratio_c = mm["s"] / st["s"], mm["cpu_s"] / st["cpu_s"]
    per = lambda c, k: ", ".join(f"{x[k]:.1f}" for x in res[c])  # noqa: E731
    md = "\n".join([
        "## Scale: streamed vs in-memory edit at a size that fits (issue 13) — `benchmarks/bench_scale.py --fps`", "",
        f"`{Path(store).name}`: {n:,} vertices x {T} frames; default solver, 3 handles, 2 keyframes at 0.2 T and 0.7 T; "
        "streamed = `stream_edit` zarr to zarr; in memory = `meshseq.load(...).to_memory()`, `meshseq.edit`, "
        f"`meshseq.save` to zarr (what `meshseq edit` does). Each run its own child, interleaved A B B A, {repeat} "
        f"rounds, medians. Load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end (2 cores). "
        f"Machine: {machine()}.", "",
        "| edit | frames/s (wall, median) | CPU s per frame (median) | peak RSS MB | walls s | CPU s |",
        "|---|---:|---:|---:|---|---|",
        f"| streamed | {T / st['s']:.2f} | {st['cpu_s'] / T:.4f} | {st['hwm_mb']:.0f} | {per('edit_view', 's')} | {per('edit_view', 'cpu_s')} |",
        f"| in memory | {T / mm['s']:.2f} | {mm['cpu_s'] / T:.4f} | {mm['hwm_mb']:.0f} | {per('edit_eager_view', 's')} | "
        f"{per('edit_eager_view', 'cpu_s')} |", "",
        f"Streamed / in memory: frames/s x{ratio_w:.2f} by wall, x{ratio_c:.2f} by CPU (bar: the streamed edit within 10 %, "
        f"i.e. >= x0.90): {'met' if min(ratio_w, ratio_c) >= 0.9 else 'met by CPU only' if ratio_c >= 0.9 else 'not met'}."])
    print(md)
    if write_doc:
        write_section("scale-fps", md)


def _noop(x):
    return x


def _burn(n):
    """Pure-Python arithmetic: what two workers get from the machine, whatever meshseq does."""
    import time

    t = time.perf_counter()
    x = 0.0
    for i in range(n):
        x += i * 0.5
    return time.perf_counter() - t


def import_cost(repeat: int = 5) -> dict:
    """Seconds to import the streamed edit in a fresh process, without and with Dask distributed, and
    whether the first imported Dask (it must not)."""
    import statistics

    code = ("import sys, time; t = time.perf_counter(); import meshseq.spec.stream{extra}; "
            "print(time.perf_counter() - t, any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules))")
    out = {}
    for key, extra in (("meshseq", ""), ("meshseq+distributed", ", distributed")):
        ts = []
        for _ in range(repeat):
            r = subprocess.run([sys.executable, "-c", code.format(extra=extra)], capture_output=True, text=True, check=True)
            sec, loaded = r.stdout.split()
            ts.append(float(sec))
            if key == "meshseq":
                out["dask_loaded"] = loaded == "True"
        out[key] = statistics.median(ts)
    return out


def bench_dask(K: int, T: int, chunk: int, repeat: int, res: float, write_doc: bool) -> None:
    """The ``--dask`` table (see the module docstring)."""
    import pickle
    import statistics
    import time

    import numpy as np

    from meshseq.datasets.streamed import open_example
    from meshseq.spec.stream import stream_edit
    from meshseq.streaming import stream_copy

    spec = {"version": 1, "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}, "hr": {"group": "foot_hr"}},
            "keyframes": [{"frame": int(0.2 * T), "handles": {"head": {"translate": [0, 0.3, 0.1]}}},
                          {"frame": int(0.7 * T), "handles": {"head": {"translate": [0.1, -0.2, 0]}}}]}
    runs = {"in-process": [], "1 worker": [], "2 workers": [], "2 workers, Dask's queuing": [],
            "2 workers, client's placement": []}
    cpus = {k: [] for k in runs}
    clients = {k: [] for k in runs}  # the client process's CPU in the stage (with a LocalCluster, the scheduler's too)
    busies = {k: [] for k in runs}  # the least busy worker's share of the stage spent in tasks
    info = {}
    load0 = os.getloadavg()
    imports = import_cost()
    print("import cost (s, median of 5):", imports, flush=True)
    with tempfile.TemporaryDirectory(prefix="bench_dask_") as d:
        src = Path(d) / "in.zarr"
        lazy = open_example("walker", subdivide=K, frames=T, resolution=res)
        n = lazy.n_vertices
        stream_copy(lazy, src, chunk_frames=chunk)
        for r in range(repeat):
            for label, w in (("in-process", None), ("1 worker", 1), ("2 workers", 2), ("2 workers, Dask's queuing", 2),
                             ("2 workers, client's placement", 2)):
                out = Path(d) / f"o{r}{w}.zarr"
                import meshseq.spacetime.distributed as dist

                sat, place = dist.SATURATION, dist.PLACE_CHUNKS
                dist.SATURATION = 1.1 if "queuing" in label else sat  # Dask's default worker-saturation, the peer
                dist.PLACE_CHUNKS = "placement" in label  # the client places the chunks (off by default)
                try:
                    rep = stream_edit(str(src), spec, out, chunk_frames=chunk, workers=w)
                finally:
                    dist.SATURATION, dist.PLACE_CHUNKS = sat, place
                t = rep["timings"]
                stage = t["dask"]["stage_seconds"] if w else t["reconstruction"]
                cpu = t["dask"]["worker_cpu_seconds"] if w else t["reconstruction_cpu"]
                runs[label].append(stage)
                cpus[label].append(cpu)
                if w:
                    clients[label].append(t["dask"]["client_cpu_seconds"])
                    busies[label].append(min(t["dask"]["worker_busy"].values()) if len(t["dask"]["worker_busy"]) == w else 0.0)
                info[label] = rep
                print(f"{label}: stage {stage:.2f} s, CPU {cpu:.2f} s, load {os.getloadavg()[0]:.1f}",
                      {k: v for k, v in t.get("dask", {}).items() if k != "worker_threads"}, flush=True)
                subprocess.run(["rm", "-rf", str(out)])
        # scheduler overhead: no-op tasks through the same kind of cluster
        from meshseq.spacetime.distributed import client_for

        client, cluster = client_for(2)
        try:
            client.gather(client.map(_noop, range(50)))
            m = 2000
            t0 = time.perf_counter()
            client.gather(client.map(_noop, range(m), pure=False))
            batch = (time.perf_counter() - t0) / m
            t0 = time.perf_counter()
            for i in range(100):
                client.submit(_noop, i, pure=False).result()
            latency = (time.perf_counter() - t0) / 100
            addrs = list(client.scheduler_info()["workers"])
            one = statistics.median(client.gather([client.submit(_burn, 3_000_000, workers=[addrs[0]], pure=False)
                                                   for _ in range(3)]))
            t0 = time.perf_counter()
            client.gather([client.submit(_burn, 3_000_000, workers=[ad], pure=False) for ad in addrs for _ in range(3)])
            capacity = 2 * 3 * one / (time.perf_counter() - t0)
        finally:
            client.close()
            cluster.close()
        rep = info["2 workers"]
    load1 = os.getloadavg()
    med = {k: statistics.median(v) for k, v in runs.items()}
    cpu = {k: statistics.median(v) for k, v in cpus.items()}
    client_cpu = {k: statistics.median(v) if v else float("nan") for k, v in clients.items()}
    busy = {k: statistics.median(v) if v else float("nan") for k, v in busies.items()}
    threads = info["2 workers"]["timings"]["dask"].get("worker_threads") or {}
    numba_threads = sorted({v["numba"] for v in threads.values()})
    per_frame_1 = cpu["1 worker"] / T  # CPU s of one single-threaded worker: its wall time on an idle core
    speedup = med["1 worker"] / med["2 workers"]
    # what one task carries: the chunk's moved-handle positions (float64), a frame range, a keyframe when it holds one
    moved = rep.get("moved_vertices", 0)
    task_bytes = chunk * moved * 3 * 8
    n_big, T_big, workers_big = 1_000_000, 100_000, 100
    per_frame_big = per_frame_1 * n_big / n
    chunk_big = max(1, 32 * 2**20 // (n_big * 3 * 4))
    tasks_big = 2 * -(-T_big // chunk_big)
    compute_big = T_big * per_frame_big / workers_big
    sched_big = tasks_big * batch
    lines = [
        "## Scale: the per-frame stage on Dask (issue 13) — `benchmarks/bench_scale.py --dask`",
        "",
        f"`stream_edit` of the walker subdivided {K}x ({n:,} vertices), {T} frames in chunks of {chunk}, from a zarr "
        "store to a zarr store, default solver (rotation handle paths, refinement where needed); the per-frame stage "
        "(pass 2: reconstruct, refine, write) timed: in-process = numba's threads in this process; N workers = a "
        "`LocalCluster` of N single-threaded worker processes; the cluster start, the solver's scatter and each "
        "worker's warm-up (its factorization and kernel loading, a one-frame solve) are excluded and given apart. "
        f"Median of {repeat}. On a shared machine (load average well above the core count) two workers do not "
        "get two idle cores: read the load line and the CPU column with the times.",
        f"Machine: {machine()}.",
        "",
        f"Load average (1 min) {load0[0]:.1f} at the start, {load1[0]:.1f} at the end; numba threads per worker: "
        f"{numba_threads}. CPU s = the CPU time of the stage (in-process: this process, all threads; workers: "
        "summed over the worker processes' tasks), per frame.",
        "",
        "| run | stage s | frames/s | vs 1 worker | CPU s per frame | client CPU s in the stage | least busy worker |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label in runs:
        lines.append(f"| {label} | {med[label]:.1f} | {T / med[label]:.2f} | x{med['1 worker'] / med[label]:.2f} | "
                     f"{cpu[label] / T:.3f} | {client_cpu[label]:.2f} | {busy[label]:.2f} |")
    lines += [
        "",
        "Client CPU = this process's CPU in the stage (the LocalCluster's scheduler runs in it, on the same 2 cores); "
        "least busy worker = the share of the stage the idler worker spent in tasks (1.00: never waiting); "
        "\"client's placement\" = the client puts each chunk on the worker with the fewest in flight "
        "(`MESHSEQ_DASK_PLACE=1`); the others: Dask's scheduler places them (the default).",
        "",
        f"2 workers / 1 worker: **x{speedup:.2f}** (bar: ≥ 1.7). What the machine gave two workers during the run: "
        f"x{capacity:.2f} (a pure-Python loop, 3 tasks on one worker vs 3 on each of two, same cluster). Scheduler overhead, 2-worker cluster: "
        f"{batch * 1e3:.2f} ms per no-op task submitted as a batch (`client.map`, {m}), {latency * 1e3:.1f} ms round trip "
        f"for one task at a time. Per frame on one worker: {per_frame_1:.3f} CPU s at {n:,} vertices "
        f"({med['1 worker'] / T:.3f} s of wall time in this run). Per-worker start "
        f"(2 workers): cluster {rep['timings']['dask']['cluster_start_seconds']:.1f} s, scatter "
        f"{rep['timings']['dask']['scatter_seconds']:.1f} s, warm-up {rep['timings']['dask']['warmup_seconds']:.1f} s.",
        f"Dask installed but unused: `import meshseq.spec.stream` (what `meshseq edit` imports) took "
        f"{imports['meshseq']:.2f} s and imported Dask: {imports['dask_loaded']}; with `import distributed` after it "
        f"{imports['meshseq+distributed']:.2f} s (what a run would pay if it imported Dask; median of 5 fresh processes).",
        f"A task carries {task_bytes / 1e6:.2f} MB of moved-handle positions ({moved:,} vertices x {chunk} frames, "
        "float64) and its frame range; the input chunk is read by the worker from the store, the output chunk "
        f"written by it into the output store; {chunk * 8} bytes of distortions come back.",
        "",
        f"Estimate, 1M vertices x 100k frames on 100 workers (one worker's CPU s per frame scaled linearly in "
        f"vertices from this run: {per_frame_big:.2f} s per frame per worker): compute {compute_big / 3600:.1f} h; "
        f"{tasks_big:,} tasks (chunks of {chunk_big} frames) x {batch * 1e3:.2f} ms = {sched_big / 60:.1f} min of "
        "scheduler time, overlapped with the compute; the keyframe solves, pass 1 (reading every frame once on the "
        "client) and the paths' pass come on top (not distributed yet).",
    ]
    md = "\n".join(lines)
    print(md)
    if write_doc:
        write_section("scale-dask", md)


BW_CHILD = r"""
import os, sys, time
import numpy as np
kind, size, reps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
if kind == "python":
    work = lambda: sum(i * 0.5 for i in range(size))  # noqa: E731
elif kind == "axpy":  # y += a x over two arrays of `size` MB each: DRAM streaming, nothing reused from cache
    x, y = np.ones(size * 2**17), np.zeros(size * 2**17)
    work = lambda: np.add(y, x * 0.5, out=y)  # noqa: E731
elif kind == "stage":  # the streamed edit's per-frame stage itself (pass 2), one process, numba on 1 thread
    import tempfile
    import meshseq
    from meshseq.spec.stream import stream_edit
    T = size
    spec = {"version": 1, "handles": {"head": {"group": "head"}, "fl": {"group": "foot_fl"}, "hr": {"group": "foot_hr"}},
            "keyframes": [{"frame": int(0.2 * T), "handles": {"head": {"translate": [0, 0.3, 0.1]}}},
                          {"frame": int(0.7 * T), "handles": {"head": {"translate": [0.1, -0.2, 0]}}}]}
    seq = meshseq.load(sys.argv[4])
    mark = {}
    def prog(done, total, s):  # the first call comes just before pass 2: wait there for the others
        if not mark:
            print("ready", flush=True)
            sys.stdin.readline()
            mark["t"], mark["c"] = time.perf_counter(), time.process_time()
        elif done == total:
            mark["dt"], mark["dc"] = time.perf_counter() - mark["t"], time.process_time() - mark["c"]
    with tempfile.TemporaryDirectory(dir=os.path.dirname(sys.argv[4])) as d:
        stream_edit(seq[:T], spec, os.path.join(d, "o.zarr"), chunk_frames=16, progress=prog)
    print(mark["dt"], mark["dc"], flush=True)
    sys.exit(0)
else:  # "solve": the per-frame stage's triangular solves, with the factor of the walker at subdivision `size`
    import scipy.sparse as sp
    from meshseq.datasets.streamed import open_example
    from meshseq.linalg.cholesky import CholeskyFactor
    F = open_example("walker", subdivide=size, frames=2).faces
    n = int(F.max()) + 1
    r, c = np.r_[F[:, 0], F[:, 1], F[:, 2]], np.r_[F[:, 1], F[:, 2], F[:, 0]]
    Adj = sp.coo_matrix((np.ones(r.size), (r, c)), (n, n)).tocsr()
    Adj = ((Adj + Adj.T) > 0).astype(float)
    L = sp.diags(np.asarray(Adj.sum(1)).ravel()) - Adj
    # what FrameSystem factors (a graph Laplacian with its handles removed: here a small diagonal instead), as it
    # does: CHOLMOD simplicial; a chunk of 16 frames is 48 columns, solved by the numba kernel (llt_solve)
    f = CholeskyFactor((L + sp.identity(n) * 1e-3).tocsc(), backend="cholmod", cholmod_mode="simplicial")
    B = np.random.default_rng(0).standard_normal((n, 48))
    f.solve(B)
    mb = sum(a.nbytes for a in f._explicit()[:3]) / 2**20
    print(f"# n={n} factor {mb:.1f} MB (values and indices), right-hand side {B.nbytes / 2**20:.1f} MB", file=sys.stderr, flush=True)
    work = lambda: f.solve(B)  # noqa: E731
work()
print("ready", flush=True)
sys.stdin.readline()
t, c = time.perf_counter(), time.process_time()
for _ in range(reps):
    work()
print(time.perf_counter() - t, time.process_time() - c, flush=True)
"""


def _bw_round(kind: str, size: int, reps: int, procs: int, store: str = "") -> list:
    """``procs`` processes doing ``reps`` units of ``kind`` each, started together; their (wall, CPU) seconds."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1"}
    ps = [subprocess.Popen([sys.executable, "-c", BW_CHILD, kind, str(size), str(reps), store], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for _ in range(procs)]
    for p in ps:
        if p.stdout.readline().strip() != "ready":
            raise SystemExit(f"bandwidth child {kind} failed: {p.stderr.read()[-2000:]}")
    for p in ps:
        p.stdin.write("go\n")
        p.stdin.flush()
    out = []
    for p in ps:
        o, e = p.communicate()
        out.append(tuple(float(x) for x in o.split()))
        note = [l for l in e.splitlines() if l.startswith("#")]
        if note:
            print(kind, size, note[0], flush=True)
    return out


def bench_bandwidth(repeat: int, write_doc: bool, store: str | None = None, frames: int = 768) -> None:
    """``--bandwidth``: does the machine give two processes twice one's throughput on memory-streaming work?
    1 process vs 2 at once (single-threaded each), interleaved ``repeat`` times: pure Python (compute only),
    ``axpy`` over 2 x 256 MB (DRAM bandwidth), and the triangular solves of a factor the size of the per-frame
    stage's at 27k and 108k vertices.  Ratio = aggregate throughput of 2 / of 1 (2 x t1 / t2)."""
    import statistics

    cases = [("python", 3_000_000, 3), ("axpy", 256, 20), ("solve", 1, 20), ("solve", 2, 5), ("stage", frames, 0)]
    tmp = None
    if store is None:  # the walker subdivided once (27k vertices), as --dask uses
        from meshseq.datasets.streamed import open_example
        from meshseq.streaming import stream_copy

        tmp = tempfile.TemporaryDirectory(prefix="bench_bw_")
        store = str(Path(tmp.name) / "in.zarr")
        stream_copy(open_example("walker", subdivide=1, frames=frames), store)
    load0 = os.getloadavg()
    res = {c: {"r": [], "t1": [], "t2": [], "c1": [], "c2": []} for c in cases}
    for _ in range(repeat):
        for c in cases:
            (w1, c1), = _bw_round(*c, 1, store)
            two = _bw_round(*c, 2, store)
            w2, c2 = max(w for w, _ in two), statistics.mean(x for _, x in two)
            res[c]["r"].append(2 * w1 / w2)
            res[c]["t1"].append(w1)
            res[c]["t2"].append(w2)
            res[c]["c1"].append(c1)
            res[c]["c2"].append(c2)
            print(c, f"1 proc {w1:.2f} s (CPU {c1:.2f}), 2 procs {w2:.2f} s (CPU {c2:.2f} each): x{2 * w1 / w2:.2f}, "
                  f"load {os.getloadavg()[0]:.1f}", flush=True)
    load1 = os.getloadavg()
    if tmp is not None:
        tmp.cleanup()
    names = {"python": "pure Python loop (compute only)", "axpy": "numpy `y += a x`, 2 x 256 MB (DRAM streaming)",
             "solve": "triangular solves (CHOLMOD simplicial factor, numba kernel), 48 columns",
             "stage": "the streamed edit's per-frame stage (pass 2, chunks of 16), no Dask"}
    lines = ["### Two processes vs one on this VM — `benchmarks/bench_scale.py --bandwidth`", "",
             f"Each case: one single-threaded process alone, then two at once doing the same work; interleaved, "
             f"median of {repeat}. Ratio = 2 x (time alone) / (time of the pair): 2.0 when the second core is free "
             f"and nothing shared limits. Load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end. "
             f"Machine: {machine()}.", "",
             "| work | 1 process s | 2 processes s | ratio (median) | ratios | CPU s 1 / 2 (each) |",
             "|---|---:|---:|---:|---|---:|"]
    for c in cases:
        r = res[c]
        label = names[c[0]] + (f", walker subdivided {c[1]}x" if c[0] == "solve" else
                               f", {Path(store).name} first {c[1]} frames" if c[0] == "stage" else "")
        lines.append(f"| {label} | {statistics.median(r['t1']):.2f} | {statistics.median(r['t2']):.2f} | "
                     f"x{statistics.median(r['r']):.2f} | {', '.join(f'{x:.2f}' for x in r['r'])} | "
                     f"{statistics.median(r['c1']):.2f} / {statistics.median(r['c2']):.2f} |")
    md = "\n".join(lines)
    print(md)
    if write_doc:
        write_section("scale-bandwidth", md)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dask", action="store_true", help="the Dask per-frame stage table instead (see above)")
    ap.add_argument("--store", help="--bandwidth: the zarr store of the per-frame stage case (default: the walker "
                    "subdivided once, written to a temporary folder)")
    ap.add_argument("--bandwidth", action="store_true", help="1 vs 2 processes on compute, DRAM-streaming and "
                    "triangular-solve work (what caps 2 Dask workers on this machine)")
    ap.add_argument("--chunk", type=int, default=None, help="--dask: frames per task (default 16)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--subdivide", type=int, default=1)
    ap.add_argument("--frames", default=None, help="default 250,500,1000 (--dask: 192)")
    ap.add_argument("--resolution", type=float, default=1.0, help="walker resolution (vertices grow as its square)")
    ap.add_argument("--edit", action="store_true", help="also the streamed edit (and the in-memory edit at the first T)")
    ap.add_argument("--eager-max", type=int, default=500, help="run the eager peers up to this T only (they hold it all)")
    ap.add_argument("--no-write-doc", action="store_true")
    ap.add_argument("--memory", metavar="STORE", help="the streamed edit of the first T frames of STORE (--frames) instead")
    ap.add_argument("--limit-gb", type=float, help="--memory: run each edit under prlimit --as=G")
    ap.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                    help="--memory: an environment variable for the children (repeatable; e.g. MALLOC_ARENA_MAX=2)")
    ap.add_argument("--cgroup-gb", type=float, help="--memory: run each edit in a cgroup v1 memory group capped at G GiB "
                    "(root; resident memory + page cache)")
    ap.add_argument("--fps", metavar="STORE", help="streamed vs in-memory edit of STORE (a size that fits), interleaved, "
                    "--repeat rounds (default 3), medians")
    ap.add_argument("--eager", metavar="STORE", help="--memory: also streamed vs in-memory edit of this (smaller) store")
    ap.add_argument("--log", default=str(Path(tempfile.gettempdir()) / "meshseq-bench-scale" / "bench_memory.log"),
                    help="--memory / --fps: the children's stderr (one file per T) and memory samples (.mem.tsv); "
                    "default in the system's temporary directory, not the working directory")
    ap.add_argument("--jobs", type=int, default=1, help="--memory: children run at once (their times then "
                    "share the cores; peak RSS is per process)")
    args = ap.parse_args(argv)
    Path(args.log).parent.mkdir(parents=True, exist_ok=True)
    if args.bandwidth:
        return bench_bandwidth(max(3, args.repeat), not args.no_write_doc, args.store,
                               int(args.frames.split(",")[0]) if args.frames else 768)
    if args.fps:
        return bench_fps(args.fps, max(3, args.repeat), not args.no_write_doc, Path(args.log),
                         dict(e.split("=", 1) for e in args.env))
    if args.memory:
        return bench_memory(args.memory, [int(t) for t in (args.frames or "250,500,1000,2000").split(",")],
                            args.limit_gb, args.eager, not args.no_write_doc, Path(args.log), args.chunk, args.jobs,
                            args.cgroup_gb, dict(e.split("=", 1) for e in args.env))
    if args.dask:  # defaults sized for a run under 5 minutes on a quiet 2-core machine
        return bench_dask(args.subdivide, int(args.frames.split(",")[0]) if args.frames else 192, args.chunk or 16,
                          args.repeat, args.resolution, not args.no_write_doc)
    Ts = [int(t) for t in (args.frames or "250,500,1000").split(",")]
    K = args.subdivide
    from meshseq.datasets.streamed import open_example

    n = open_example("walker", subdivide=K, frames=2, resolution=args.resolution).n_vertices
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as d:
        for T in Ts:
            z, npz = Path(d) / f"w{T}.zarr", Path(d) / f"w{T}.npz"
            eager = T <= args.eager_max
            cases = [("write_stream", z)] + ([("write_eager", npz)] if eager else []) + [("read_stream", z)] + (
                [("read_eager", npz)] if eager else [])
            if args.edit:
                cases += [("edit_stream", z)] + ([("edit_eager", npz)] if T == Ts[0] else [])
            res = {c: run(c, K, T, p, args.resolution) for c, p in cases}
            if args.edit:
                res["edit_stream"]["fps"] = T / res["edit_stream"]["s"]
                if "edit_eager" in res:
                    res["edit_eager"]["fps"] = T / res["edit_eager"]["s"]
            rows.append((T, res))
            print(T, {c: (round(r["rss_mb"]), round(r["s"], 1)) for c, r in res.items()}, flush=True)
            for c in ("write_eager", "read_eager"):
                res.setdefault(c, {"rss_mb": float("nan"), "s": float("nan")})
            for p in (z, npz, Path(str(z) + ".out.zarr")):
                subprocess.run(["rm", "-rf", str(p)])
    lines = [
        "## Scale: peak memory vs frames (issue 13) — `benchmarks/bench_scale.py`",
        "",
        f"Walker (resolution {args.resolution:g}) subdivided {K}x: {n:,} vertices; each case in its own child process, peak RSS from "
        "`ru_maxrss`. Streamed = zarr store written / read one chunk at a time; eager (peer) = the whole "
        "array built, saved and loaded as `.npz`. Times are inflated by a loaded 2-core machine.",
        f"Machine: {machine()}.",
        "",
        "| frames | write streamed MB | write eager MB | read streamed MB | read eager MB | write streamed s | write eager s |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for T, r in rows:
        lines.append(f"| {T} | {r['write_stream']['rss_mb']:.0f} | {r['write_eager']['rss_mb']:.0f} | "
                     f"{r['read_stream']['rss_mb']:.0f} | {r['read_eager']['rss_mb']:.0f} | "
                     f"{r['write_stream']['s']:.1f} | {r['write_eager']['s']:.1f} |")
    if args.edit:
        lines += ["", "Streamed edit (`stream_edit`, default solver, 3 handles, 2 keyframes; reading the zarr store, "
                  "writing a zarr store) and the in-memory peer (`meshseq.edit` on the loaded sequence) at the first T:", "",
                  "| frames | edit streamed MB | edit streamed frames/s | edit in memory MB | edit in memory frames/s |",
                  "|---:|---:|---:|---:|---:|"]
        for T, r in rows:
            e, m = r["edit_stream"], r.get("edit_eager")
            lines.append(f"| {T} | {e['rss_mb']:.0f} | {e['fps']:.1f} | " + (f"{m['rss_mb']:.0f} | {m['fps']:.1f} |" if m else "– | – |"))
    g = lambda c: rows[-1][1][c]["rss_mb"] / rows[0][1][c]["rss_mb"]  # noqa: E731
    lines += ["", f"Growth of peak RSS from T = {Ts[0]} to {Ts[-1]}: write streamed x{g('write_stream'):.2f}, "
              f"read streamed x{g('read_stream'):.2f}; eager peers (nan: not run above T = {args.eager_max}, they "
              f"hold every frame) x{g('write_eager'):.2f} / x{g('read_eager'):.2f}.",
              (f"Streamed edit: x{g('edit_stream'):.2f}." if args.edit else ""),
              "Not measured: the 1M-vertex x 1,000-frame edit under a 4 GB limit; the Dask table is `--dask`."]
    md = "\n".join(lines)
    print(md)
    if not args.no_write_doc:
        write_section("scale", md)


if __name__ == "__main__":
    main()
