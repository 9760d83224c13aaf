"""Keyframe ALS with and without the heavy-ball extrapolation (``spacetime.keyframes.ALS_MOMENTUM``), on the
keyframes of the default edits of ``bench_spacetime.py`` (walker 420, horse gallop, elephant gallop).

For each case the keyframes' linear start is captured from a default Editor; then ``als_keyframes`` runs
from it (no fold repair, so that only the iterations differ) with plain ALS (10 iterations, the former
default) and with the heavy ball at several iteration counts.  Reported per case: eq. (2) energy of every
keyframe relative to 10 plain iterations, the largest distance to the 10-plain and to a 40-plain-iteration
shape (relative to the bounding-box diagonal), and the CPU time (``time.process_time``, median of 3).
Writes the "keyframe-als" section of docs/benchmarks.md.
Run: ``nice -n 10 .venv/bin/python benchmarks/bench_keyframe_als.py``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_spacetime as B  # noqa: E402
from _report import machine, write_section  # noqa: E402

from meshseq.spacetime import keyframes as K  # noqa: E402
from meshseq.spec import editor_from_spec  # noqa: E402

MOMENTUM = 0.7  # the factor measured (ALS_MOMENTUM, the default, is 0: plain ALS)
RUNS = [(10, 0.0), (5, MOMENTUM), (6, MOMENTUM), (8, MOMENTUM), (10, MOMENTUM)]


def case(make):
    c = make()
    if c is None:
        return None
    name, seq, spec = c
    ed = editor_from_spec(seq, spec)
    sys_, fr = ed.system, ed.keyframes
    Vk = seq.vertices[fr]
    cap = {}
    orig = K.als_keyframes

    def spy(system, Vk_, cons, U0, iterations, tol=0.0, repair=True, momentum=None):
        cap.update(cons=cons, U0=U0)
        return orig(system, Vk_, cons, U0, iterations, tol, repair, momentum)

    K.als_keyframes = spy
    try:
        ed._solve_keyframes(fr, ed.iterations, init="method")
    finally:
        K.als_keyframes = orig
    cons, U0 = cap["cons"], cap["U0"]

    def run(it, m):
        cpu = []
        for _ in range(3):
            c0 = time.process_time()
            U = orig(sys_, Vk, cons, U0, it, repair=False, momentum=m)[0]
            cpu.append(time.process_time() - c0)
        return U, statistics.median(cpu)

    U10, t10 = run(10, 0.0)
    U40 = orig(sys_, Vk, cons, U0, 40, repair=False, momentum=0.0)[0]
    e10 = sys_.distortion(Vk, U10)
    rows = []
    for it, m in RUNS:
        U, t = (U10, t10) if (it, m) == (10, 0.0) else run(it, m)
        e = sys_.distortion(Vk, U) / e10
        d10 = np.linalg.norm(U - U10, axis=2).max(axis=1).max() / ed.diagonal
        d40 = np.linalg.norm(U - U40, axis=2).max(axis=1).max() / ed.diagonal
        label = f"{it} plain" + (" (**default**)" if it == ed.iterations else "") if m == 0 else f"{it} heavy-ball ({m})"
        rows.append(f"| {name.split(' (')[0]} ({len(fr)} keyframes) | {label} | {', '.join(f'{x:.3f}' for x in e)} | "
                    f"{d10:.4f} | {d40:.4f} | {t:.3f} ({t / t10:.2f}) |")
    return rows


def main():
    l0 = os.getloadavg()[0]
    rows = []
    for make in (B.horse_case, B.elephant_case, B.walker_case):
        r = case(make)
        if r:
            rows += r
            print("\n".join(r), flush=True)
    md = ["## Keyframe ALS: the heavy ball (issue 15, `bench_keyframe_als.py`)", "",
          f"{machine()}; load {l0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (CPU times, medians of 3). "
          "The keyframes of the default edits, from their linear start, without the fold repair. Energy: eq. (2) of "
          "each keyframe over that of 10 plain iterations (the default); distances: the largest over the "
          "keyframes, over the bounding-box diagonal.  The heavy ball is off by default (`ALS_MOMENTUM = 0`): with 6 "
          "iterations the elephant's default edit kept 1 folded triangle beyond the input after the fold repair and the "
          "horse head edit's in-between lift dipped below its test's bound (tests/spacetime, real data).", "",
          "| case | iterations | energy / 10 plain | max dist to 10 plain | max dist to 40 plain | CPU s (x 10 plain) |",
          "|---|---|---|---|---|---|"] + rows + [""]
    write_section("keyframe-als", "\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
