"""Spacetime editing benchmark (issue 4): a ~15k-vertex x 420-frame edit, the horse gallop and the crane.

For each case: time per stage and in total (median of repeated runs, each with a fresh Editor so the
factorization and keyframe solves are included), peak traced memory against the output array, and a
plain per-frame peer measured in the same run: every frame's eq. (1) system assembled and solved with
``scipy.sparse.linalg.spsolve`` (same right-hand sides), on a subset of frames and extrapolated.

Run: ``.venv/bin/python benchmarks/bench_spacetime.py`` (writes its section of docs/benchmarks.md).
"""

from __future__ import annotations

import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section  # noqa: E402

import meshseq  # noqa: E402
from meshseq.datasets import walker  # noqa: E402
from meshseq.spacetime import Editor, HandleTarget, load_spec  # noqa: E402
from meshseq.spacetime._kernels import rhs_batch  # noqa: E402
from meshseq.spacetime.reconstruct import batched_local_frames  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REPEAT = 5
BASELINE_FRAMES = 12


def walker_case():
    seq = walker(frames=420, resolution=1.55)
    h = {k: seq.groups[k] for k in ("foot_fl", "foot_fr", "foot_hl", "foot_hr", "head")}

    def make(**kw):
        ed = Editor(seq, h, iterations=6, **kw)
        for k, tr in ((60, [0.0, 0.15, 0.0]), (200, [0.05, 0.2, 0.0]), (350, [0.0, 0.1, 0.05])):
            ed.set_keyframe(k, {"head": HandleTarget(translate=tr)})
        return ed

    return "walker (built-in), resolution 1.55, 3 keyframes on the head, feet held", seq, make


def spec_case(name, path, spec_file, faces=None):
    seq = meshseq.load(path)
    spec = load_spec(ROOT / "examples" / spec_file)

    def make(**kw):
        return Editor.from_spec(seq, spec, **kw)

    return name, seq, make


def run(make, **kw):
    make(**kw).propagate(report=False)  # warm-up: numba caches, page faults
    ts, reps = [], []
    for _ in range(REPEAT):
        ed = make(**kw)
        t0 = time.perf_counter()
        res = ed.propagate(report=False)
        ts.append(time.perf_counter() - t0)
        reps.append(res.report["timings"])
    i = int(np.argsort(ts)[len(ts) // 2])
    return statistics.median(ts), reps[i], res


def peak_memory(make, **kw):
    ed = make(**kw)
    ed.system  # the factorization is built outside the traced region? no: include it
    ed._system = None
    tracemalloc.start()
    tracemalloc.reset_peak()
    res = ed.propagate(report=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak, res.sequence.vertices.nbytes


def spsolve_baseline(ed, res):
    """Per-frame peer: assemble L_ff of each frame and spsolve it (rhs from the same rotations)."""
    seq = ed.seq
    Vs = seq.vertices
    sys_ = ed.system
    con = sys_.constrained
    free = sys_.free
    frames = [t for t in range(seq.n_frames) if t not in ed.keyframes][:: max(1, seq.n_frames // BASELINE_FRAMES)]
    frames = frames[:BASELINE_FRAMES]
    out = res.sequence.vertices
    D = None
    times = []
    from meshseq.geometry import edge_weights

    for t in frames:
        Fr = batched_local_frames(Vs[t : t + 1], seq.faces, sys_.rings)
        # the same rotations as the edit: recover them from the edited frame (best fit)
        D = sys_.rotations(Vs[t : t + 1], out[t : t + 1])
        t0 = time.perf_counter()
        W = edge_weights(Vs[t], seq.faces, ed.weights)
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        b = rhs_batch(W, Vs[t : t + 1], D)[:, 0, :]
        Lff = L[free][:, free].tocsc()
        rhs = b[free] - L[free][:, con] @ out[t, con]
        x = spla.spsolve(Lff, rhs)
        times.append(time.perf_counter() - t0)
        del Fr, x
    return statistics.median(times), len(frames)


def section_for(name, seq, make, kw_list):
    lines = [f"### {name}", "", f"{seq.n_vertices} vertices, {seq.n_faces} faces, {seq.n_frames} frames.", ""]
    lines.append("| variant | total s | factor | keyframes | trajectories | rotations | reconstruction | "
                 "per frame ms | peak traced MB (x output) |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    first = None
    for label, kw in kw_list:
        tot, tm, res = run(make, **kw)
        peak, outb = peak_memory(make, **kw)
        first = first or (tot, res, make(**kw))
        solved = max(1, res.report["counts"]["frames_solved"])
        lines.append(
            f"| {label} | {tot:.2f} | {tm.get('factor', 0):.2f} | {tm.get('keyframes', 0):.2f} | "
            f"{tm.get('trajectories', 0):.2f} | {tm.get('rotations', 0):.2f} | {tm.get('reconstruction', 0):.2f} | "
            f"{1000 * tm.get('reconstruction', 0) / solved:.1f} | {peak / 2**20:.0f} ({peak / outb:.2f}x) |")
    tot, res, ed = first
    per, k = spsolve_baseline(ed, res)
    solved = res.report["counts"]["frames_solved"]
    base_total = per * solved
    lines += ["", f"Per-frame peer (scipy `spsolve` of each frame's assembled system, median of {k} frames, "
              f"extrapolated to the {solved} reconstructed frames): {1000 * per:.1f} ms/frame, "
              f"{base_total:.1f} s — the batched reconstruction is **{base_total / max(res.report['timings']['reconstruction'], 1e-9):.0f}x** "
              f"faster on that stage, the whole first-row edit {base_total / tot:.1f}x.", ""]
    return lines, tot, base_total


def main():
    md = ["## Spacetime editing (issue 4)", "",
          f"{machine()}. Load from other jobs on this shared machine inflates absolute times; ratios are within one run.",
          "Each total is the median of 5 `Editor.propagate(report=False)` runs (after one warm-up) with a fresh `Editor` "
          "(factorization and keyframe solves included; reading the data excluded). Peak memory: tracemalloc "
          "peak during one propagate (numpy arrays; the Cholesky factor lives in C and is not traced), "
          "against the output array.", ""]
    name, seq, make = walker_case()
    lines, tot, base = section_for(name, seq, make, [("uniform, linear keyframe start", {"keyframe_init": "linear"}),
                                                     ("uniform, subspace keyframe start (paper)", {"keyframe_init": "subspace"})])
    md += lines
    goal = [f"Goal (15k x 420, uniform, a few keyframes): <= 2 s — {'met' if tot <= 2 else 'NOT met'} ({tot:.2f} s); "
            f">= 20x the per-frame peer — {'met' if base / tot >= 20 else 'NOT met'} ({base / tot:.1f}x).", ""]
    md += goal
    horse = DATA / "horse_gallop" / "obj"
    if horse.exists():
        n, s, mk = spec_case("horse gallop (Sumner & Popovic 2004), examples/horse_gallop.toml", horse, "horse_gallop.toml")
        md += section_for(n, s, mk, [("as the example (subspace start)", {}), ("linear keyframe start", {"keyframe_init": "linear"})])[0]
    crane = DATA / "crane" / "crane.pc2"
    if crane.exists():
        n, s, mk = spec_case("crane (Vlasic et al. 2008), examples/crane.json", crane, "crane.json")
        md += section_for(n, s, mk, [("as the example (subspace start)", {}), ("linear keyframe start", {"keyframe_init": "linear"})])[0]
    md += ["The paper needed ~50 min of precomputation and 30 min of solving at the horse's 15k x 420 scale."]
    text = "\n".join(md)
    write_section("spacetime", text)
    print(text)


if __name__ == "__main__":
    main()
