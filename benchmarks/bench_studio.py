"""Studio: server-side cost of one drag event at about 10k vertices (the crane, 10002 vertices).

A drag event is one gizmo pose: set the keyframe target and re-solve that keyframe with a few
warm-started ALS iterations (:meth:`meshseq.studio.session.EditSession.drag`), then update the
scene (positions only).  The peer is the full keyframe solve run on release.  Target: <= 50 ms
per drag event.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section

EVENTS = 30
FRAMES = 40


def load_crane():
    from meshseq import load

    obj, pc2 = DATA / "crane" / "crane.obj", DATA / "crane" / "crane.pc2"
    if not pc2.exists():
        return None
    return load(pc2, faces=obj)[:FRAMES]


def main() -> None:
    from meshseq.studio import EditSession
    from meshseq.studio.app import Studio

    seq = load_crane()
    source = "crane (Vlasic et al. 2008)"
    if seq is None:
        from meshseq.datasets import load as dload

        seq = dload("walker")
        source = "walker (crane data absent)"
    seq = seq.replace(name="bench")
    up = seq.vertices[0] @ np.array([0.0, 1.0, 0.0])
    top, bottom = int(np.argmax(up)), int(np.argmin(up))
    frame = seq.n_frames // 2

    t0 = time.perf_counter()
    studio = Studio(EditSession(seq), port=0).start()
    s = studio.session
    s.create_handle(top, mode="sphere", radius=0.04 * seq.diagonal, name="top")
    s.create_handle(bottom, mode="sphere", radius=0.04 * seq.diagonal, name="bottom")
    setup = time.perf_counter() - t0

    # first event: the editor is built and factored here
    t0 = time.perf_counter()
    s.drag("top", frame, [0.0, 0.0, 0.0])
    first = time.perf_counter() - t0

    step = 0.002 * seq.diagonal
    solve, job = [], []
    for i in range(1, EVENTS + 1):
        t = np.array([i * step, 0.5 * i * step, 0.0])
        t0 = time.perf_counter()
        s.drag("top", frame, t)
        solve.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        studio._run_job(("drag", {"name": "top", "frame": frame, "translate": t + step}))
        job.append(time.perf_counter() - t0)
    ids = s.state.handles["top"].ids
    target = seq.vertices[frame, ids].mean(0) + np.array([EVENTS * step, 0.5 * EVENTS * step, 0.0]) + step
    reach = float(np.linalg.norm(s.previews[frame][ids].mean(0) - target)) / seq.diagonal
    release = []
    for i in range(3):
        t0 = time.perf_counter()
        s.drag("top", frame, [EVENTS * step + i * step, 0.0, 0.0], final=True)
        release.append(time.perf_counter() - t0)
    studio.stop()

    med = lambda xs: 1000 * statistics.median(xs)
    p90 = lambda xs: 1000 * float(np.percentile(xs, 90))
    bytes_per_update = seq.n_vertices * 3 * 4
    md = f"""## Studio: re-solve per drag event

{source}: {seq.n_vertices} vertices, {seq.n_faces} faces, keyframe {frame} of {seq.n_frames} frames;
two sphere handles ({s.state.handles['top'].ids.size} and {s.state.handles['bottom'].ids.size} vertices);
{EVENTS} drag events; {machine()}.

| step | median ms | p90 ms |
|---|---|---|
| drag event: set target + {s.drag_iterations} warm ALS iterations (`EditSession.drag`) | {med(solve):.1f} | {p90(solve):.1f} |
| drag event as the worker runs it (solve + scene update, positions only) | {med(job):.1f} | {p90(job):.1f} |
| peer: release, full ALS ({s.editor().iterations} warm iterations) | {med(release):.1f} | {p90(release):.1f} |
| first event (builds and factors the editor) | {1000 * first:.0f} | |
| studio start + two handles | {1000 * setup:.0f} | |

After the last drag event the handle centroid is {reach:.1e} diagonals from its target.

Target: <= 50 ms per drag event at 10k vertices — {"met" if med(job) <= 50 else "NOT met"}
(median {med(job):.1f} ms). Each update sends {bytes_per_update / 1024:.0f} KiB of float32 positions
(the existing mesh's vertices), not the mesh. Bursts of gizmo events are coalesced: one solve for
the latest pose, never a queue of solves.
"""
    print(md)
    write_section("studio", md)


if __name__ == "__main__":
    main()
