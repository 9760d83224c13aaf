"""The report's share of the default edit (issue 15): the fused per-frame quality pass against the separate
measures it replaced, interleaved in one process, and both against the fair peers of ``bench_spacetime.py``.

For each sequence (horse gallop, elephant gallop, the 420-frame walker; the cases of ``bench_spacetime.py``)
the default edit (``Editor.propagate(report=True)``, a fresh Editor per run) runs ``BENCH_REPEAT`` times (3)
with ``QualityAccumulator.fused`` True and False in turn (False: the separate measures, numpy volumes and folds
since the separate numba face kernel was removed; the tests' oracle, not the former report pass); then
``bench_spacetime.peers`` on the same edit.
Wall and CPU (``time.process_time``, every thread) are medians.  Writes the "spacetime-report" section of
docs/benchmarks.md.  Run: ``nice -n 10 .venv/bin/python benchmarks/bench_report_pass.py [horse elephant walker]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_spacetime as B  # noqa: E402
from _report import machine, write_section  # noqa: E402

from meshseq.spacetime import quality as Q  # noqa: E402
from meshseq.spec import editor_from_spec  # noqa: E402

REPEAT = int(os.environ.get("BENCH_REPEAT", 3))
CASES = {"horse": B.horse_case, "elephant": B.elephant_case, "walker": B.walker_case}
_FUSED = [True]
_init = Q.QualityAccumulator.__init__


def _patched(self, *a, **k):
    _init(self, *a, **k)
    self.fused = _FUSED[0]


def case(name):
    c = CASES[name]()
    if c is None:
        return [f"({name}: data not found, skipped)", ""]
    _, seq, spec = c
    editor_from_spec(seq, spec).propagate(report=True)  # warm-up
    runs, keep, l0 = {True: [], False: []}, None, os.getloadavg()[0]
    for _ in range(REPEAT):
        for fused in (True, False):
            _FUSED[0] = fused
            ed = editor_from_spec(seq, spec)
            c0, t0 = time.process_time(), time.perf_counter()
            res = ed.propagate(report=True)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            tm = res.report["timings"]
            runs[fused].append({"wall": wall, "cpu": cpu, **{k: tm.get(k, 0.0) for k in (
                "report", "keyframes", "trajectories", "rotations", "reconstruction", "fold_repair", "factor")}})
            if fused and keep is None:
                keep = (ed, res)
    ed, res = keep
    solved = res.report["counts"]["frames_solved"]
    pr = B.peers(ed, res, solved)
    fair = min(v[0] for k, v in pr.items() if k in ("splu", "cholespy"))
    med = lambda f, k: statistics.median(r[k] for r in runs[f])  # noqa: E731
    lines = [f"### {name}: {seq.n_vertices} vertices x {seq.n_frames} frames ({solved} reconstructed); load "
             f"{l0:.1f} -> {os.getloadavg()[0]:.1f}", "",
             "| report pass | whole edit s (CPU s) | report s (share) | keyframes | trajectories | reconstruction (fold repair) "
             "| x fair peer's reconstruction |", "|---|---|---|---|---|---|---|"]
    for f in (True, False):
        lines.append(f"| {'**fused** (this branch)' if f else 'separate measures (numpy volumes and folds)'} | {med(f, 'wall'):.2f} "
                     f"({med(f, 'cpu'):.2f}) | {med(f, 'report'):.3f} ({100 * med(f, 'report') / med(f, 'wall'):.1f} %) | "
                     f"{med(f, 'keyframes'):.2f} | {med(f, 'trajectories'):.2f} | {med(f, 'reconstruction'):.2f} "
                     f"({med(f, 'fold_repair'):.2f}) | **{fair / med(f, 'wall'):.2f}x** |")
    lines += ["", "Fair peer (same run): " + "; ".join(f"{k} {v[0]:.2f} s" for k, v in pr.items()
                                                         if k in ("splu", "cholespy", "cholespy solve only")), ""]
    return lines


def main(names):
    Q.QualityAccumulator.__init__ = _patched
    md = ["## The report's share of the default edit (issue 15, `bench_report_pass.py`)", "",
          f"{machine()}; medians of {REPEAT} interleaved runs, fresh Editor each; \"x fair peer\" = the fastest fair "
          "peer's reconstruction alone over the whole default edit (as in the bars of the spacetime section).", ""]
    for n in names:
        md += case(n)
        print("\n".join(md), flush=True)
    write_section("spacetime-report", "\n".join(md))


if __name__ == "__main__":
    main(sys.argv[1:] or list(CASES))
