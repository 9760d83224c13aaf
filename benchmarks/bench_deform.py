"""Keyframe deformer vs libigl's ARAP on the static meshes of ../shared/data/static.

Same constraints for both (a fixed patch at one end of the longest axis; a patch at the other end
moved by 20% of the diagonal and turned by 30 degrees), same initial guess (rest with the
constrained rows at their targets), cotan weights.  Timings are medians over interleaved repeats in
one run; ratios are taken within the run.  Energies are all evaluated with meshseq's eq. (2)
energy.  Run: ``.venv/bin/python benchmarks/bench_deform.py [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section  # noqa: E402

MESHES = ["bunny.off", "cheburashka.off", "camelhead.off", "armadillo.obj"]


def constraints(V):
    ext = V.max(0) - V.min(0)
    ax = int(np.argmax(ext))
    x = V[:, ax]
    span = x.max() - x.min()
    lo = np.flatnonzero(x <= x.min() + 0.1 * span)
    hi = np.flatnonzero(x >= x.max() - 0.1 * span)
    diag = float(np.linalg.norm(ext))
    th = np.radians(30.0)
    a = np.zeros(3)
    a[(ax + 2) % 3] = 1.0
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
    off = np.zeros(3)
    off[(ax + 1) % 3] = 0.2 * diag
    c = V[hi].mean(0)
    ids = np.concatenate([lo, hi])
    return ids, np.concatenate([V[lo], (V[hi] - c) @ R.T + c + off])


def load_static(name: str):
    """``(V, F, ids, targets)`` of ``../shared/data/static/<name>`` with the benchmark's constraints, or None."""
    from meshseq import io as mio

    path = DATA / "static" / name
    if not path.exists():
        print(f"skip {name}: not found at {path}")
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = mio.load(path)
    V, F = seq.vertices[0], seq.faces
    ids, tg = constraints(V)
    return V, F, ids, tg


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bench_fig2() -> str:
    """Paper Fig. 2 on the real meshes: a crude box cage spoils the subspace result, ALS repairs it."""
    from meshseq.deform import Deformer
    from meshseq.geometry import box_mesh

    rows = []
    for name in MESHES[:3]:
        loaded = load_static(name)
        if loaded is None:
            continue
        V, F, ids, tg = loaded
        diag = float(np.linalg.norm(V.max(0) - V.min(0)))
        good = Deformer(V, F, ids, "cotan")
        box = Deformer(V, F, ids, "cotan", control_mesh=box_mesh(V.min(0) - 0.05 * diag, V.max(0) + 0.05 * diag))
        e = [good.solve(tg, method="subspace").energies[0], box.solve(tg, method="subspace").energies[0],
             good.solve(tg, init="subspace", iterations=10, tol=0).energies[-1],
             box.solve(tg, init="subspace", iterations=10, tol=0).energies[-1],
             good.solve(tg, init="rest", iterations=10, tol=0).energies[-1]]
        rows.append(f"| {name} | {e[0]:.4g} | {e[1]:.4g} | {e[2]:.4g} | {e[3]:.4g} ({e[1] / e[3]:.0f}x lower) | {e[4]:.4g} |")
    return f"""
Paper Fig. 2: the subspace result with the automatic cage vs a crude box cage (bounding box + 5%),
and 10 ALS iterations from each (energies as above):

| mesh | subspace, auto cage | subspace, box cage | + 10 it (auto) | + 10 it (box) | rest + 10 it |
|---|---|---|---|---|---|
{chr(10).join(rows)}
"""


def bench_cholesky(repeat: int) -> str:
    """Factor + 1,200-column solve of the camelhead's constrained cotan Laplacian, every backend."""
    from meshseq.deform import ArapSystem
    from meshseq.linalg import CholeskyFactor, available_backends

    loaded = load_static("camelhead.off")
    if loaded is None:
        return ""
    V, F, ids, _ = loaded
    A = ArapSystem(V, F, ids, "cotan").L_ff
    B = np.random.default_rng(0).normal(size=(A.shape[0], 1200))
    rows = []
    for name in available_backends():
        tf = statistics.median(timed(lambda: CholeskyFactor(A, backend=name))[0] for _ in range(repeat))
        f = CholeskyFactor(A, backend=name)
        ts = statistics.median(timed(lambda: f.solve(B))[0] for _ in range(max(1, repeat // 2)))
        t3 = statistics.median(timed(lambda: f.solve(B[:, :3]))[0] for _ in range(repeat))
        rows.append(f"| {name} | {1e3 * tf:.0f} | {1e3 * t3:.2f} | {1e3 * ts:.0f} |")
    return f"""
Sparse Cholesky backends (`meshseq.linalg.CholeskyFactor`) on the camelhead's constrained cotan
Laplacian `L_ff` ({A.shape[0]} rows), medians:

| backend | factor ms | solve 3 columns ms | solve 1,200 columns ms |
|---|---|---|---|
{chr(10).join(rows)}
"""


def run(repeat: int) -> str:
    import igl

    from meshseq.deform import Deformer
    from meshseq.linalg import available_backends

    rows_t, rows_e = [], []
    for name in MESHES:
        loaded = load_static(name)
        if loaded is None:
            continue
        V, F, ids, tg = loaded
        U0 = V.copy()
        U0[ids] = tg
        d = Deformer(V, F, ids, "cotan")
        d.solve(tg, iterations=2)  # compile / warm caches

        def igl_pre():
            data = igl.ARAPData()
            data.energy = igl.ARAP_ENERGY_TYPE_SPOKES
            data.max_iter = 10
            igl.arap_precomputation(V, F, 3, ids.astype(np.int32), data)
            return data

        data = igl_pre()
        tb, ti, t10, i10, tnp = [], [], [], [], []
        for _ in range(repeat):
            tb.append(timed(lambda: Deformer(V, F, ids, "cotan"))[0])
            ti.append(timed(igl_pre)[0])
            t10.append(timed(lambda: d.solve(tg, iterations=10, tol=0))[0])
            i10.append(timed(lambda: igl.arap_solve(tg, data, U0))[0])
        os.environ["MESHSEQ_NO_NUMBA"] = "1"
        for _ in range(max(1, repeat // 3)):
            tnp.append(timed(lambda: d.solve(tg, iterations=10, tol=0))[0])
        del os.environ["MESHSEQ_NO_NUMBA"]
        conv = d.solve(tg, iterations=1000, tol=1e-4)
        tconv = statistics.median(timed(lambda: d.solve(tg, iterations=1000, tol=1e-4))[0] for _ in range(max(1, repeat // 2)))
        dk = igl.ARAPData()
        dk.energy = igl.ARAP_ENERGY_TYPE_SPOKES
        dk.max_iter = conv.iterations
        igl.arap_precomputation(V, F, 3, ids.astype(np.int32), dk)
        tconv_igl = statistics.median(timed(lambda: igl.arap_solve(tg, dk, U0))[0] for _ in range(max(1, repeat // 2)))
        m = statistics.median
        rows_t.append(
            f"| {name} | {len(V)} | {1e3 * m(tb):.0f} | {1e3 * m(ti):.0f} | {1e3 * m(t10):.1f} | {1e3 * m(i10):.1f} | "
            f"**{m(t10) / m(i10):.2f}** | {1e3 * m(t10) / 10:.2f} | {1e3 * m(tnp):.0f} | {conv.iterations} | "
            f"{1e3 * tconv:.0f} | {1e3 * tconv_igl:.0f} |"
        )
        # energies: rest vs subspace init (+ libigl after 10 at the same start)
        r5, r10 = d.solve(tg, iterations=5, tol=0), d.solve(tg, iterations=10, tol=0)
        tcm, _ = timed(lambda: d.subspace(tg))  # first call builds the control mesh and the MVC weights
        tsub, (Us, _) = timed(lambda: d.subspace(tg))
        s5 = d.solve(tg, iterations=5, tol=0, init="subspace")
        s10 = d.solve(tg, iterations=10, tol=0, init="subspace")
        e_igl = d.energy(igl.arap_solve(tg, data, U0))
        dd = igl.ARAPData()
        dd.max_iter = 10
        igl.arap_precomputation(V, F, 3, ids.astype(np.int32), dd)
        e_igl_def = d.energy(igl.arap_solve(tg, dd, U0))
        nc = d._subspace.Vc.shape[0]
        rows_e.append(
            f"| {name} | {d.energy(U0):.4g} | {r5.energies[-1]:.4g} | {r10.energies[-1]:.4g} | {d.energy(Us):.4g} | "
            f"{s5.energies[-1]:.4g} | {s10.energies[-1]:.4g} | {e_igl:.4g} | {e_igl_def:.4g} | {nc} | {tcm:.1f} | {1e3 * tsub:.0f} |"
        )
        print(rows_t[-1])
        print(rows_e[-1])
    md = f"""## Keyframe deformer (ALS) vs libigl ARAP — `benchmarks/bench_deform.py`

{machine()}; backends {available_backends()} (used: cholespy unless CHOLMOD imports), numba local step.
The machine was shared with other engineers' jobs during the run: every figure is the median of
{repeat} interleaved repeats (meshseq and libigl alternating), and ratios are taken within this run.
Constraints: a patch at one end of the longest axis fixed, a patch at the other end moved by 20% of
the bounding-box diagonal and turned 30 degrees; cotan weights; start = rest with the constrained
rows at their targets (`init="rest"`); libigl with `ARAP_ENERGY_TYPE_SPOKES` (the same energy).

| mesh | n | build ms | libigl precompute ms | 10 it ms | libigl 10 it ms | ratio | ms / it | numpy path 10 it ms | it to converge (tol 1e-4) | converge ms | libigl same it ms |
|---|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows_t)}

Energy (eq. 2, cotan, meshseq's evaluation for every column) after 5 and 10 iterations from the rest
start and from the subspace start; the subspace solution alone; libigl after 10 iterations from the
rest start (SPOKES: raw cotangents, which diverges on meshes with negative weights; DEFAULT:
spokes-and-rims).  The first subspace call builds the control mesh and the MVC weights
(seconds column); later calls reuse them (ms column).

| mesh | start | rest 5 it | rest 10 it | subspace alone | subspace + 5 it | subspace + 10 it | libigl SPOKES 10 it | libigl DEFAULT 10 it | control vertices | control mesh + MVC s | subspace solve ms |
|---|---|---|---|---|---|---|---|---|---|---|---|
{chr(10).join(rows_e)}
""" + bench_fig2() + bench_cholesky(repeat)
    return md


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    md = run(a.repeat)
    if not a.no_write:
        write_section("deform", md)
    print(md)


if __name__ == "__main__":
    main()
