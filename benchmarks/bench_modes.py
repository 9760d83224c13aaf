"""Shape quality of the §4 modes on the real sequences (issue 9, item 6), two ways, same run.

Each case runs one mode with the DEFAULT solver settings (the spec holds only the mode's section and
its handles) twice: ``every`` (every target frame a keyframe, solved on its own by the keyframe ALS:
what the modes did before) and ``propagate`` (the paper's propagation: a few keyframes — the first and
last frame, each footprint's first and last frame, at least one every ``KEY_SPACING`` frames — solved by
the ALS, the rotations interpolated to the other frames, which are solved by eq. (1) with the mode's
handle positions as boundary conditions; ``meshseq.modes._solve``).  Both are measured afresh by
:func:`meshseq.spacetime.quality.measure` against the input the mode solved (for path editing: the
input moved rigidly along the new path, i.e. what the solve had to keep), with the propagated run's
keyframes as "keyframes" for both rows (so in-between / key compares the same frames).

Columns: keyframes (in brackets: how many of them the propagation added after a first pass because a
propagated frame came out more than ``_solve.REKEY_ABOVE`` times the keyframes' largest distortion),
volume ratio range over every frame, folded triangles max/frame (in brackets: beyond the
triangles the input itself flips within ±2 frames), the largest per-frame p99 of ``|log(l/l0)|``,
in-between over keyframe distortion (max over frames), in-between frames against the same frames solved
as keyframes (the largest distortion over the propagated run's in-between frames, over the same in the
``every`` row: what the propagation loses, whichever frames are keys; a frame-by-frame ratio is
dominated by frames the edit barely deforms), jitter (mean second difference, output
over input: all vertices / moved ones), the mode's constraint error (largest, relative to the diagonal),
wall and CPU time (``time.process_time``; medians of ``REPEAT`` runs) with their ratios against the
``every`` row of the same run, and the 1-minute load average when the row was measured.

Bars (issue 9): volume within ±3 %, 0 folds beyond the input's, in-between/key ≤ 1.5, jitter ≤ 1.05,
p99 stretch ≤ 0.3.

Run: ``.venv/bin/python benchmarks/bench_modes.py [case ...]`` (writes its section of docs/benchmarks.md
when every case ran).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _report import DATA, machine, write_section  # noqa: E402
from cranehelpers import crane_soles  # noqa: E402  (the soles the real-data tests use)

import meshseq  # noqa: E402
from meshseq.modes import _solve  # noqa: E402
from meshseq.modes.filtering import filter_sequence  # noqa: E402
from meshseq.modes.footprints.detect import detect_all  # noqa: E402
from meshseq.modes.mixing import mix  # noqa: E402
from meshseq.modes.path.edit import transform_along_path  # noqa: E402
from meshseq.spacetime.handles import select_handles  # noqa: E402
from meshseq.spacetime.quality import QualityAccumulator, measure  # noqa: E402
from meshseq.spec import load_spec, run_sections  # noqa: E402

REPEAT = int(os.environ.get("BENCH_REPEAT", "1"))
WAYS = ("every", "propagate")


def _load(path, faces=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return meshseq.load(DATA / path, faces=None if faces is None else DATA / faces)


def crane_footprints():
    seq = _load("crane/crane.pc2", "crane/crane.obj").frames("0:60")
    feet = crane_soles(seq)
    fps = detect_all(seq, feet)
    foot = max(fps, key=lambda n: len(fps[n]))
    spec = {"version": 1, "handles": {n: {"vertices": ids.tolist()} for n, ids in feet.items()},
            "footprints": {"handles": list(feet), "edits": [{"handle": foot, "index": 0, "translate": [0, 0, 0.1]}]}}
    return seq, seq, lambda: run_sections(seq, load_spec(spec), None, None, None)


def crane_path():
    seq = _load("crane/crane.pc2", "crane/crane.obj").frames("0:60")
    feet = crane_soles(seq)
    c = seq.vertices.mean(1)
    g = c[:, [0, 2]]
    d = g[-1] - g[0]
    L = float(np.linalg.norm(d))
    d /= L
    side = np.array([-d[1], d[0]])
    s = np.linspace(0, 1.2 * L, 9)
    pts = g[0] + s[:, None] * d + (0.25 * (s / L) ** 2)[:, None] * side  # bends sideways by 0.25 over the walk
    points = [[float(p[0]), float(c[0, 1] * 0), float(p[1])] for p in pts]
    spec = {"version": 1, "handles": {n: {"vertices": ids.tolist()} for n, ids in feet.items()},
            "path": {"feet": list(feet), "points": points}}
    sp = load_spec(spec)
    moved, _ = transform_along_path(seq, points, sp.path.up, sp.path.smoothing, sp.path.new_smoothing, sp.path.timing)
    return seq, moved, lambda: run_sections(seq, sp, None, None, None)


HORSE = {"head": {"sphere": {"frame": 0, "center": [0.073, 1.30, 0.568], "radius": 0.12}},
         "front_hoof": {"sphere": {"frame": 0, "center": [-0.117, 0.015, 0.095], "radius": 0.07}},
         "hind_hooves": {"sphere": {"frame": 0, "center": [0.10, 0.047, -0.726], "radius": 0.09}}}


def horse_mixing(pairs=("head",), frames=os.environ.get("BENCH_MIX_FRAMES", "0:32")):
    """The gallop's head follows the head of the gallop's first 32 frames slowed to 48 (a resampled
    variant of the same capture), the hooves held."""
    seq = _load("horse_gallop/obj")
    sp = load_spec({"version": 1, "handles": HORSE})
    h = select_handles(sp.handles, seq)
    src = seq.frames(frames)
    pairs = [(p, p) for p in os.environ.get("BENCH_MIX_PAIRS", ",".join(pairs)).split(",")]
    hold = [n for n in HORSE if n not in dict(pairs)]
    return seq, seq, lambda: mix(seq, h, src, h, pairs, hold=hold)


def horse_collapse_mixing(frames=os.environ.get("BENCH_COLLAPSE_FRAMES", "0:24")):
    """The gallop's head follows the head of the collapsing horse (Sumner & Popović's cloth-simulated
    collapse; a handle of its own vertex order, chosen by the same sphere on its frame 0), anchored at
    the rest frame (``align="rest"``: the collapse is another kind of motion, a trajectory fit of it onto
    the gallop's head loop turned it 173° so the head rose), the hooves held.  By default its first 24
    frames, resampled onto the gallop's 48: the sag before the cloth crumples (the collapse itself keeps
    0.945 - 1.013 of its volume there, p99 stretch <= 0.26 against its frame 0; over 48 frames it loses 74 %
    and reaches 0.60, a demand no held-hooves edit of the gallop can meet: ``horse mixing collapse 48``)."""
    seq = _load("horse_gallop/obj")
    d = np.load(DATA / "horse_collapse" / "horse_collapse.npz")
    a, b = (int(x) for x in frames.split(":"))
    src = meshseq.MeshSequence(d["vertices"][a:b].astype(float), d["faces"])
    h = select_handles(load_spec({"version": 1, "handles": HORSE}).handles, seq)
    hs = select_handles(load_spec({"version": 1, "handles": {"head": HORSE["head"]}}).handles, src)
    return seq, seq, lambda: mix(seq, h, src, hs, [("head", "head")], align="rest", hold=["front_hoof", "hind_hooves"])


COW = {"head": {"sphere": {"frame": 0, "center": [0.956, 0.848, 0.015], "radius": 0.15}},
       "hoof_fl": {"sphere": {"frame": 0, "center": [0.236, -0.023, 0.166], "radius": 0.07}},
       "hoof_fr": {"sphere": {"frame": 0, "center": [0.239, -0.021, -0.172], "radius": 0.07}},
       "hoof_hl": {"sphere": {"frame": 0, "center": [-0.677, -0.024, 0.194], "radius": 0.07}},
       "hoof_hr": {"sphere": {"frame": 0, "center": [-0.676, -0.027, -0.198], "radius": 0.07}}}


def _cow_filter(kind):
    seq = _load("elastic_cow/elastic_cow.mdd", "elastic_cow/elastic_cow.obj")
    spec = {"version": 1, "handles": COW, "filter": {"kind": kind}}
    return seq, seq, lambda: run_sections(seq, load_spec(spec), None, None, None)


CASES = {
    "crane footprints": crane_footprints,
    "crane path": crane_path,
    "horse mixing": horse_mixing,
    "horse mixing collapse": horse_collapse_mixing,
    "horse mixing collapse 48": lambda: horse_collapse_mixing("0:48"),
    "cow filter cartoon": lambda: _cow_filter("cartoon"),
    "cow filter gaussian": lambda: _cow_filter("gaussian"),
}


def run_way(solve, way):
    _solve.DEFAULT_KEYS = way
    try:
        times, cpus = [], []
        for _ in range(REPEAT):
            t0, c0 = time.perf_counter(), time.process_time()
            out, rep = solve()
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
    finally:
        _solve.DEFAULT_KEYS = "propagate"
    return out, rep, (statistics.median(times), statistics.median(cpus))


def frame_distortion(ref, out) -> np.ndarray:
    """``(T,)`` distortion of every frame of ``out`` against ``ref`` (exact, every one-ring)."""
    acc = QualityAccumulator(ref.vertices, ref.faces, sample=None)
    acc.add(slice(0, ref.n_frames), out.vertices)
    return acc.distortion.copy()


def main(names):
    lines = ["| case | way | keyframes (re-keyed) | volume ratio min – max | folded max/frame (beyond the input's) |"
             " p99 stretch | in-between / key distortion | in-between max / same frames keyed | jitter all / moved |"
             " constraint error | wall (vs every) | CPU (vs every) | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        seq, ref, solve = CASES[name]()
        res = {way: run_way(solve, way) for way in WAYS}
        keys = res["propagate"][1].get("keyframes", [])
        t_every = res["every"][2]
        # the in-between frames against the same frames solved as keyframes (the every row): what the
        # propagation loses (the ratio to the keyframes' largest also moves with which frames are keys)
        d_every = frame_distortion(ref, res["every"][0])
        between = np.setdiff1d(np.arange(ref.n_frames), keys)
        for way, (out, rep, t) in res.items():
            d_way = d_every if way == "every" else frame_distortion(ref, out)
            same = d_way[between].max() / d_every[between].max() if between.size else float("nan")
            q = measure(ref, out, keys)
            v, d, j, fo = q["volume_ratio"], q["distortion"], q["jitter"], q["folded_faces"]
            r = d["inbetween_over_keyframes"]
            ce = rep.get("constraint_error", {}).get("max", float("nan"))
            nk = f"{len(rep.get('keyframes', []))} ({len(rep.get('advanced_rekeyed', []))})"
            row = (f"| {name} | {way} | {nk} | {v['min']:.3f} – {v['max']:.3f} | "
                   f"{fo['max']} ({fo['beyond_input']['max']}) | {q['edge_stretch']['p99_max']:.3f} | "
                   f"{'–' if r is None else f'{r:.2f}'} | {same:.2f} | {j['ratio']:.3f} / "
                   f"{'–' if j['moved_ratio'] is None else format(j['moved_ratio'], '.3f')} | {ce:.1e} | "
                   f"{t[0]:.1f} s ({t[0] / t_every[0]:.2f}×) | {t[1]:.1f} s ({t[1] / t_every[1]:.2f}×) | "
                   f"{os.getloadavg()[0]:.1f} |")
            print(row, flush=True)
            lines.append(row)
    return lines


if __name__ == "__main__":
    names = sys.argv[1:] or list(CASES)
    lines = main(names)
    if set(names) == set(CASES):
        text = ("## The §4 modes: propagated vs every frame keyed (issue 9 item 6)\n\n"
                "The §4 modes on the real sequences, default solver settings, two ways (`benchmarks/bench_modes.py`). "
                f"{machine()}; times are medians of {REPEAT} run(s) on a loaded shared machine "
                "(compare the ratios within a case; the CPU ratio is the one to trust under load).\n"
                "`every`: every frame a keyframe (before); `propagate` (the default): keyframes at the ends, at each "
                "footprint's first and last frame, at the peaks of the edit's non-rigid demand and at least every 8 "
                "frames, the rest propagated with the mode's handle positions as boundary conditions; an "
                "in-between frame that comes out more than 1.4x the keyframes' largest distortion is made a "
                "keyframe and the frames between its neighbouring keys solved again (in brackets); keyframes "
                "with at most 200 folds go through the in-between frames' local fold repair "
                "(docs/advanced.md \"How the modes solve\").  Measured against the input the mode solved (path: the "
                "input moved rigidly along the new path), frame by frame: each frame is solved with that input "
                "frame as its rest shape, and a filter's reference is the input frame too: the cow's volume "
                "changes by itself (its landings squash it to 0.45 – 0.88 within three frames), the Gaussian "
                "smooths the squash out of the handles' motion and those frames (63 – 64, 122 – 124) come out "
                "up to 1.065 of the input's, within ±3 % elsewhere.  Bars: volume 0.97 – 1.03, 0 folds beyond "
                "the input's, p99 stretch ≤ 0.3, in-between/key ≤ 1.5, jitter ≤ 1.05.\n\n" + "\n".join(lines))
        write_section("modes", text)
