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

Usage: ``python benchmarks/bench_scale.py [--subdivide 1] [--frames 250,500,1000] [--no-write-doc]``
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
case, K, T, path = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
t0 = time.perf_counter()
if case == "write_stream":
    stream_copy(open_example("walker", subdivide=K, frames=T), path)
elif case == "write_eager":
    lazy = open_example("walker", subdivide=K, frames=T)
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


def run(case: str, K: int, T: int, path: Path) -> dict:
    r = subprocess.run([sys.executable, "-c", CHILD, case, str(K), str(T), str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{case} T={T} failed:\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subdivide", type=int, default=1)
    ap.add_argument("--frames", default="250,500,1000")
    ap.add_argument("--no-write-doc", action="store_true")
    args = ap.parse_args(argv)
    Ts = [int(t) for t in args.frames.split(",")]
    K = args.subdivide
    from meshseq.datasets.streamed import open_example

    n = open_example("walker", subdivide=K, frames=2).n_vertices
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as d:
        for T in Ts:
            z, npz = Path(d) / f"w{T}.zarr", Path(d) / f"w{T}.npz"
            res = {c: run(c, K, T, p) for c, p in (("write_stream", z), ("write_eager", npz),
                                                      ("read_stream", z), ("read_eager", npz))}
            rows.append((T, res))
            print(T, {c: (round(r["rss_mb"]), round(r["s"], 1)) for c, r in res.items()}, flush=True)
            for p in (z, npz):
                subprocess.run(["rm", "-rf", str(p)])
    lines = [
        "## Scale: peak memory vs frames (issue 13) — `benchmarks/bench_scale.py`",
        "",
        f"Walker subdivided {K}x: {n:,} vertices; each case in its own child process, peak RSS from "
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
    g = lambda c: rows[-1][1][c]["rss_mb"] / rows[0][1][c]["rss_mb"]  # noqa: E731
    lines += ["", f"Growth of peak RSS from T = {Ts[0]} to {Ts[-1]}: write streamed x{g('write_stream'):.2f}, "
              f"read streamed x{g('read_stream'):.2f}; eager peers x{g('write_eager'):.2f} / x{g('read_eager'):.2f}.",
              "Not measured yet (not built yet): a streamed edit, the 1M-vertex run under a 4 GB limit, Dask workers."]
    md = "\n".join(lines)
    print(md)
    if not args.no_write_doc:
        write_section("scale", md)


if __name__ == "__main__":
    main()
