"""Shape quality of default edits on the real sequences (issue 9), against the paper's baselines.

Each case is a spec in ``examples/quality/`` holding only ``[handles]`` and ``[[keyframes]]``, so the
solver runs its DEFAULT settings.  For each case and each row (the default; the default before issue 9's
second pass, i.e. eq. (5) handle paths and no refinement, ``handle_paths="curve", refine_target=0``; the
former default ``keyframe_init="subspace"`` start; the optional volume offset; and the paper's comparison
baselines ``propagation="local_translation"`` (Fig. 4) and ``"displacement"`` (Fig. 3)) the table gives, from
:func:`meshseq.spacetime.quality.measure` (computed afresh, independent of the editor's own report):
the volume ratio range over every frame, folded triangles (normal against the input's; in brackets those
on triangles the input itself does not flip within ±2 frames), the largest
per-frame 99th percentile of ``|log(l/l0)|``, in-between over keyframe distortion (max over frames),
the jitter ratio (mean second difference, output over input, every vertex and the moved ones), the
edit's wall time and CPU time (medians of ``REPEAT`` runs; ratios against the "before" row of the same
run: on a loaded machine the CPU ratio is the steadier one), the wall time of the in-between fold repair
(the report's ``timings.fold_repair``, and its share of the edit) and, for the default row, the report's
cost (``report=True`` over ``report=False``, medians, same run).

Bars: volume within ±3 %, 0 folds, in-between/keyframe distortion ≤ 1.5, jitter ≤ 1.05, p99 stretch
≤ 0.3, time ≤ the linear start's.

Run: ``.venv/bin/python benchmarks/bench_quality.py [case ...]`` (writes its section of docs/benchmarks.md
when every case ran).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section  # noqa: E402

import meshseq  # noqa: E402
from meshseq.pipeline import edit_with_report  # noqa: E402
from meshseq.spec import load_spec  # noqa: E402
from meshseq.spacetime.quality import measure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "quality"
REPEAT = int(os.environ.get("BENCH_REPEAT", "3"))
#: BENCH_ROWS="default;before": only the rows whose labels start so, ';'-separated (the section is not written)
ONLY = [r.strip() for r in os.environ.get("BENCH_ROWS", "").split(";") if r.strip()]

#: name -> (input below ../shared/data, faces or None, spec)
CASES = {
    "crane": ("crane/crane.pc2", None, "crane_hand_raise.json"),
    "horse": ("horse_gallop/obj", None, "horse_head_hoof.toml"),
    "elephant": ("elephant_gallop/elephant_gallop.npz", None, "elephant_head.toml"),
    "cow": ("elastic_cow/elastic_cow.mdd", "elastic_cow/elastic_cow.obj", "cow_head.toml"),
}

#: row label -> solver overrides
ROWS = {
    "default": {},
    "before (eq. 5 paths, no refinement)": {"handle_paths": "curve", "refine_target": 0},
    "subspace start": {"keyframe_init": "subspace"},
    "volume offset": {"volume": "offset"},
    "local_translation (Fig. 4)": {"propagation": "local_translation"},
    "displacement (Fig. 3)": {"propagation": "displacement"},
}


def load_case(name):
    path, faces, spec = CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = meshseq.load(DATA / path, faces=None if faces is None else DATA / faces)
    return seq, load_spec(EXAMPLES / spec)


def run(seq, spec, overrides, repeat=REPEAT, report=False):
    """``(quality, median wall s, report, median CPU s, median fold-repair wall s)`` of ``repeat`` edits."""
    times, cpus, repairs, out = [], [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out, rep = edit_with_report(seq, spec, report=report, **overrides)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        repairs.append(rep.get("timings", {}).get("fold_repair", 0.0))
    frames = sorted(k.frame for k in spec.keyframes)
    return (measure(seq, out, frames), statistics.median(times), rep, statistics.median(cpus),
            statistics.median(repairs))


def fmt_row(case, label, res, base, extra=" – |"):
    q, t, _, cpu, rep_s = res
    v, d, j = q["volume_ratio"], q["distortion"], q["jitter"]
    r = d["inbetween_over_keyframes"]
    fo = q["folded_faces"]
    beyond = fo["beyond_input"]
    return (f"| {case} | {label} | {v['min']:.3f} – {v['max']:.3f} | {fo['max']} ({beyond['max']}; "
            f"{len(beyond['frames'])} fr) | {q['edge_stretch']['p99_max']:.3f} | {'–' if r is None else f'{r:.2f}'} | "
            f"{j['ratio']:.3f} / {j['moved_ratio']:.3f} | {t:.1f} s ({t / base[1]:.2f}×) | "
            f"{cpu:.1f} s ({cpu / base[3]:.2f}×) | {rep_s:.2f} s ({100 * rep_s / t:.0f} %) |{extra}")


def main(names):
    lines = ["| case | row | volume ratio min – max | folded max/frame (beyond the input's; frames) | p99 stretch |"
             " in-between / key distortion | jitter all / moved | edit time (vs before) | edit CPU (vs before) |"
             " fold repair (of the edit) | report cost |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        seq, spec = load_case(name)
        run(seq, spec, {}, repeat=1, report=True)  # warm-up: imports, numba caches, first-call costs
        rows = {k: v for k, v in ROWS.items() if not ONLY or any(k.startswith(o) for o in ONLY)}
        res = {label: run(seq, spec, ov, repeat=REPEAT if label != "subspace start" else 1) for label, ov in rows.items()}
        t_rep = run(seq, spec, {}, report=True)[1] if "default" in res else 1.0
        base = res.get("before (eq. 5 paths, no refinement)", (None, 1.0, None, 1.0, 0.0))
        for label, r in res.items():
            extra = f" +{100 * (t_rep / r[1] - 1):.0f} % |" if label == "default" else " – |"
            row = fmt_row(name, label, r, base, extra)
            print(row, flush=True)
            lines.append(row)
    return lines


if __name__ == "__main__":
    names = sys.argv[1:] or list(CASES)
    lines = main(names)
    if set(names) == set(CASES) and not ONLY:
        text = (f"Shape quality of default edits on the real sequences (`benchmarks/bench_quality.py`, issue 9). "
                f"{machine()}; times are medians of {REPEAT} runs (the subspace row: 1) on a loaded shared machine "
                "(compare the ratios).\n"
                "Specs: `examples/quality/` (handles and keyframes only).  Bars: volume within 0.97 – 1.03 on every "
                "frame, 0 folded triangles, p99 |log(l/l0)| ≤ 0.3, in-between/keyframe distortion ≤ 1.5, jitter ≤ 1.05.\n\n"
                + "\n".join(lines))
        write_section("quality", text)
