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
``python benchmarks/bench_scale.py --dask [--subdivide 1] [--frames 64] [--chunk 4] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import json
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
print(json.dumps({"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "s": dt}))
"""


def run(case: str, K: int, T: int, path: Path, res: float) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, case, str(K), str(T), str(path), str(res)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{case} T={T} failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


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
    runs = {"in-process": [], "1 worker": [], "2 workers": []}
    info = {}
    with tempfile.TemporaryDirectory(prefix="bench_dask_") as d:
        src = Path(d) / "in.zarr"
        lazy = open_example("walker", subdivide=K, frames=T, resolution=res)
        n = lazy.n_vertices
        stream_copy(lazy, src, chunk_frames=chunk)
        for r in range(repeat):
            for label, w in (("in-process", None), ("1 worker", 1), ("2 workers", 2)):
                out = Path(d) / f"o{r}{w}.zarr"
                rep = stream_edit(str(src), spec, out, chunk_frames=chunk, workers=w)
                t = rep["timings"]
                stage = t["dask"]["stage_seconds"] if w else t["reconstruction"]
                runs[label].append(stage)
                info[label] = rep
                print(label, round(stage, 2), t.get("dask", {}), flush=True)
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
    med = {k: statistics.median(v) for k, v in runs.items()}
    per_frame_1 = med["1 worker"] / T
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
        f"Median of {repeat}. The 2-core machine is shared with five other sessions "
        "(load 6-12), so two workers do not get two idle cores.",
        f"Machine: {machine()}.",
        "",
        "| run | stage s | frames/s | vs 1 worker |",
        "|---|---:|---:|---:|",
    ]
    for label in runs:
        lines.append(f"| {label} | {med[label]:.1f} | {T / med[label]:.2f} | x{med['1 worker'] / med[label]:.2f} |")
    lines += [
        "",
        f"2 workers / 1 worker: **x{speedup:.2f}** (bar: ≥ 1.7). What the machine gave two workers during the run: "
        f"x{capacity:.2f} (a pure-Python loop, 3 tasks on one worker vs 3 on each of two, same cluster). Scheduler overhead, 2-worker cluster: "
        f"{batch * 1e3:.2f} ms per no-op task submitted as a batch (`client.map`, {m}), {latency * 1e3:.1f} ms round trip "
        f"for one task at a time. Per frame on one worker: {per_frame_1:.3f} s at {n:,} vertices. Per-worker start "
        f"(2 workers): cluster {rep['timings']['dask']['cluster_start_seconds']:.1f} s, scatter "
        f"{rep['timings']['dask']['scatter_seconds']:.1f} s, warm-up {rep['timings']['dask']['warmup_seconds']:.1f} s.",
        f"A task carries {task_bytes / 1e6:.2f} MB of moved-handle positions ({moved:,} vertices x {chunk} frames, "
        "float64) and its frame range; the input chunk is read by the worker from the store, the output chunk "
        f"written by it into the output store; {chunk * 8} bytes of distortions come back.",
        "",
        f"Estimate, 1M vertices x 100k frames on 100 workers (per-frame cost scaled linearly in vertices from this "
        f"run: {per_frame_big:.1f} s per frame per worker): compute {compute_big / 3600:.1f} h; "
        f"{tasks_big:,} tasks (chunks of {chunk_big} frames) x {batch * 1e3:.2f} ms = {sched_big / 60:.1f} min of "
        "scheduler time, overlapped with the compute; the keyframe solves, pass 1 (reading every frame once on the "
        "client) and the paths' pass come on top (not distributed yet).",
    ]
    md = "\n".join(lines)
    print(md)
    if write_doc:
        write_section("scale-dask", md)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dask", action="store_true", help="the Dask per-frame stage table instead (see above)")
    ap.add_argument("--chunk", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--subdivide", type=int, default=1)
    ap.add_argument("--frames", default="250,500,1000")
    ap.add_argument("--resolution", type=float, default=1.0, help="walker resolution (vertices grow as its square)")
    ap.add_argument("--edit", action="store_true", help="also the streamed edit (and the in-memory edit at the first T)")
    ap.add_argument("--eager-max", type=int, default=500, help="run the eager peers up to this T only (they hold it all)")
    ap.add_argument("--no-write-doc", action="store_true")
    args = ap.parse_args(argv)
    if args.dask:
        return bench_dask(args.subdivide, int(args.frames.split(",")[0]), args.chunk, args.repeat, args.resolution,
                          not args.no_write_doc)
    Ts = [int(t) for t in args.frames.split(",")]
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
