"""Spacetime editing benchmark (issues 4 and 15): what a user runs, against fair peers in the same run.

Cases: the built-in walker at 15,274 vertices x 420 frames, the horse gallop (examples/horse_gallop.toml)
and the elephant gallop (handles and keyframes defined here), each with

- the DEFAULT settings (a spec holding only handles and keyframes: uniform weights, ALS from the
  linear start, refinement and fold repair, rotation-following handle paths) and every option (uniform / cotan weights, linear / subspace start), timed as the
  whole ``Editor.propagate(report=True)`` with a fresh Editor (factorization, keyframe solves and
  report included; reading the data excluded), broken down into keyframes / propagation / report;
- peers for the reconstruction stage, given the same rotations (fitted to the default edit's output,
  outside the timing) and the same handle positions: the FAIR peer, what one would write first —
  ``scipy.sparse.linalg.splu`` of the uniform ``L_ff`` factored once, then for every frame its
  right-hand side (meshseq's own numba kernel) and one solve; the same factored once with cholespy;
  and the WEAK peer, every frame's system assembled and ``spsolve``-d (uniform, and cotan for the cotan rows).
  Per-frame peers are timed on a subset of frames and extrapolated to the frames the edit solves;
- a peer for the keyframe stage: libigl's ARAP (precomputation + 10 iterations) at every keyframe, to
  the positions our edit gave the constrained vertices; the bars also quote the fair peer's
  reconstruction plus these keyframe solves against our whole edit.

Also: triangular-solve throughput (GFlop/s against this machine's measured matrix-multiply peak),
chunk sizes, and the command line (``meshseq --version`` cold, ``meshseq edit`` on the horse
gallop tiled to 420 frames against the library call).

Run: ``.venv/bin/python benchmarks/bench_spacetime.py`` (writes its sections of docs/benchmarks.md);
``... bench_spacetime.py cli`` reruns only the command-line part.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import DATA, machine, write_section  # noqa: E402

import meshseq  # noqa: E402
from meshseq.geometry import edge_weights  # noqa: E402
from meshseq.linalg import CholeskyFactor, available_backends  # noqa: E402
from meshseq.linalg._trisolve import COLUMN_BLOCK  # noqa: E402
from meshseq.linalg.cholesky import NUMBA_SOLVE_COLUMNS  # noqa: E402
from meshseq.pipeline import edit_with_report  # noqa: E402
from meshseq.spacetime import Editor  # noqa: E402
from meshseq.spec import editor_from_spec, editor_to_spec, load_spec  # noqa: E402
from meshseq.spacetime._kernels import rhs_batch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REPEAT = int(os.environ.get("BENCH_REPEAT", 3))
PEER_FRAMES = 48  # fair peers: frames timed (evenly spaced), extrapolated
WEAK_FRAMES = 10  # weak peers: frames timed
VENV_BIN = Path(sys.executable).parent

VARIANTS = [  # [0] the default, [1] its cotan twin, [2] the other start, [3] its cotan twin
    ("**default** (uniform, linear start)", {}),
    ("cotan, linear start", {"weights": "cotan"}),
    ("uniform, subspace start", {"keyframe_init": "subspace"}),
    ("cotan, subspace start", {"weights": "cotan", "keyframe_init": "subspace"}),
]
NO_REUSE = ("cotan, linear start, no factor reuse (every frame refactored)", {"weights": "cotan"})


def spec_without_solver(path: Path) -> dict:
    """The example's handles and keyframes only: the settings a user gets by default."""
    d = load_spec(path).to_dict()
    d.pop("solver", None)
    return d


def walker_case():
    seq = meshseq.datasets.load("walker", frames=420, resolution=1.55)
    spec = {"version": 1,
            "handles": {k: {"group": k} for k in ("foot_fl", "foot_fr", "foot_hl", "foot_hr", "head")},
            "keyframes": [{"frame": f, "handles": {"head": {"translate": tr}}}
                          for f, tr in ((60, [0.0, 0.15, 0.0]), (200, [0.05, 0.2, 0.0]), (350, [0.0, 0.1, 0.05]))]}
    return "walker (built-in, `resolution=1.55`), 3 keyframes on the head, feet held", seq, spec


def horse_case():
    path = DATA / "horse_gallop" / "obj"
    if not path.exists():
        return None
    return ("horse gallop (Sumner & Popovic 2004), handles and keyframes of examples/horse_gallop.toml",
            meshseq.load(path), spec_without_solver(ROOT / "examples" / "horse_gallop.toml"))


def elephant_case():
    path = DATA / "elephant_gallop" / "elephant_gallop.npz"
    if not path.exists():
        return None
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 72 zero-area faces
        seq = meshseq.load(path)
    V = seq.vertices[0]
    front = np.flatnonzero(V[:, 2] > 0.6)
    top = V[front[np.argmax(V[front, 1])]]
    head = np.flatnonzero(np.linalg.norm(V - top, axis=1) < 0.15)
    low = V[:, 1] < 0.05
    spec = {"version": 1,
            "handles": {"head": {"vertices": head.tolist()},
                        "front_feet": {"vertices": np.flatnonzero(low & (V[:, 2] > 0)).tolist()},
                        "hind_feet": {"vertices": np.flatnonzero(low & (V[:, 2] <= 0)).tolist()}},
            "keyframes": [{"frame": 6, "handles": {"head": {"translate": [0.0, 0.12, 0.05]}}},
                          {"frame": 30, "handles": {"head": {"translate": [0.0, 0.1, -0.05]}}}]}
    return "elephant gallop (Sumner & Popovic 2004), head sphere lifted at 2 keyframes, feet held", seq, spec


def timed_edit(seq, spec, kw, reuse=True):
    ed = editor_from_spec(seq, spec, **kw)
    if not reuse:
        ed.system.reuse_tolerance = 0.0
    t0 = time.perf_counter()
    res = ed.propagate(report=True)
    total = time.perf_counter() - t0
    tm = res.report["timings"]
    return {"total": total, "keyframes": tm.get("keyframes", 0.0), "report": tm.get("report", 0.0),
            "reconstruction": tm.get("reconstruction", 0.0), "factorizations": ed.system.n_factorizations,
            "reused": getattr(ed.system, "n_reused", 0), "solved": res.report["counts"]["frames_solved"]}, ed, res


def med(runs, key):
    return statistics.median(r[key] for r in runs)


def median_run(runs):
    """The run whose total is the median (lower median for an even count)."""
    return sorted(runs, key=lambda r: r["total"])[(len(runs) - 1) // 2]


def _numpy_rhs(W, d, V, D):
    """``b_i = sum_j w_ij/2 (D_i + D_j)(v_i - v_j)`` with sparse products (what one writes first)."""
    LV = d[:, None] * V - W @ V
    WD = (W @ D.reshape(-1, 9)).reshape(-1, 3, 3)
    DV = np.einsum("nij,nj->ni", D, V)
    return 0.5 * (np.einsum("nij,nj->ni", D, LV) + np.einsum("nij,nj->ni", WD, V) - W @ DV)


def peers(ed, res, frames_solved):
    """Reconstruction peers on the default edit's rotations; ``{name: (seconds for frames_solved, per frame)}``.

    Fair peers: factor the uniform ``L_ff`` once; per frame, what the paper's step 5 needs, in plain
    vectorized numpy: the frame's local frames, its rotations ``Δ = Fr exp(l) Fr^T`` from per-vertex
    logarithms, the right-hand side by sparse products, one solve.  (The logarithms are those of the
    rotations fitted to our output, prepared untimed; the keyframe interpolation they stand for is
    K multiply-adds per vertex.)  "solve only": rotations given, meshseq's numba right-hand side and
    one solve per frame: the bare cost of per-frame solves.
    """
    from meshseq.geometry import local_frames
    from meshseq.rotations.quaternion import log_to_matrix, matrix_to_quat_wxyz, quat_log

    seq, sys_ = ed.seq, ed.system
    Vs, out = seq.vertices, res.sequence.vertices
    con, free = sys_.constrained, sys_.free
    todo = [t for t in range(seq.n_frames) if t not in ed.keyframes]
    pick = todo[:: max(1, len(todo) // PEER_FRAMES)][:PEER_FRAMES]
    W = edge_weights(Vs[0], seq.faces, "uniform").tocsr().astype(np.float64)
    d = np.asarray(W.sum(axis=1)).ravel()
    L = (sp.diags(d) - W).tocsr()
    Lff, Lfc = L[free][:, free].tocsc(), L[free][:, con].tocsr()
    D, logs = {}, {}
    for t in pick:  # untimed: the same rotations as the edit, and their logarithms in the local frames
        D[t] = sys_.rotations(Vs[t : t + 1], out[t : t + 1])
        Fr = local_frames(Vs[t], seq.faces, sys_.rings)
        logs[t] = quat_log(matrix_to_quat_wxyz(np.swapaxes(Fr, -1, -2) @ D[t][0] @ Fr))
    result = {}
    facs = [("splu", lambda: spla.splu(Lff))]
    if "cholespy" in available_backends():
        facs.append(("cholespy", lambda: CholeskyFactor(Lff, backend="cholespy")))
    for name, make in facs:
        t0 = time.perf_counter()
        f = make()
        t_fac = time.perf_counter() - t0
        per, bare = [], []
        for t in pick:
            t0 = time.perf_counter()
            Fr = local_frames(Vs[t], seq.faces, sys_.rings)
            Dt = Fr @ log_to_matrix(logs[t]) @ np.swapaxes(Fr, -1, -2)
            b = _numpy_rhs(W, d, Vs[t], Dt)
            f.solve(np.ascontiguousarray(b[free] - Lfc @ out[t, con]))
            per.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = rhs_batch(W, Vs[t : t + 1], D[t])[:, 0, :]
            f.solve(np.ascontiguousarray(b[free] - Lfc @ out[t, con]))
            bare.append(time.perf_counter() - t0)
        result[name] = (t_fac + statistics.median(per) * frames_solved, statistics.median(per))
        result[f"{name} solve only"] = (t_fac + statistics.median(bare) * frames_solved, statistics.median(bare))
    for kind in ("uniform", "cotan"):
        per = []
        for t in pick[:: max(1, len(pick) // WEAK_FRAMES)][:WEAK_FRAMES]:
            t0 = time.perf_counter()
            Wt = edge_weights(Vs[t], seq.faces, kind)
            Lt = (sp.diags(np.asarray(Wt.sum(axis=1)).ravel()) - Wt).tocsr()
            b = rhs_batch(Wt, Vs[t : t + 1], D[t])[:, 0, :]
            spla.spsolve(Lt[free][:, free].tocsc(), b[free] - Lt[free][:, con] @ out[t, con])
            per.append(time.perf_counter() - t0)
        result[f"spsolve {kind}"] = (statistics.median(per) * frames_solved, statistics.median(per))
    return result


def keyframe_peer(ed, res):
    """libigl's ARAP at every keyframe (what one would call first for the keyframe solves): precomputation
    with the editor's constrained vertices, then ``arap_solve`` (10 iterations, as the editor's default)
    to the positions the edit gave them, from the original frame with those rows set.  Seconds for all
    keyframes (median of 3), or None without libigl."""
    try:
        import igl
    except ImportError:
        return None
    con = ed.system.constrained.astype(np.int64)
    F = ed.seq.faces.astype(np.int64)
    out = res.sequence.vertices
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        for f in ed.keyframes:
            V = np.ascontiguousarray(ed.seq.vertices[f])
            data = igl.ARAPData()
            data.energy = igl.ARAP_ENERGY_TYPE_SPOKES
            data.max_iter = ed.iterations
            igl.arap_precomputation(V, F, 3, con, data)
            tg = np.ascontiguousarray(out[f, con])
            U0 = V.copy()
            U0[con] = tg
            igl.arap_solve(tg, data, U0)
        runs.append(time.perf_counter() - t0)
    return statistics.median(runs)


def case_section(name, seq, spec, extra_variants=()):
    variants = list(VARIANTS) + list(extra_variants)
    timed_edit(seq, spec, {})  # warm-up (numba caches, page faults)
    runs = {label: [] for label, _ in variants}
    keep = {}
    for _ in range(REPEAT):  # interleaved, so load drifts hit every variant alike
        for label, kw in variants:
            r, ed, res = timed_edit(seq, spec, kw, reuse=label != NO_REUSE[0])
            runs[label].append(r)
            if label == VARIANTS[0][0]:
                keep.setdefault(label, (ed, res))  # the default edit, for the peers (the others are dropped)
            del ed, res
    ed, res = keep[VARIANTS[0][0]]
    solved = res.report["counts"]["frames_solved"]
    pr = peers(ed, res, solved)
    fair = min(v[0] for k, v in pr.items() if k in ("splu", "cholespy"))
    kpeer = keyframe_peer(ed, res)
    lines = [f"### {name}", "", f"{seq.n_vertices} vertices, {seq.n_faces} faces, {seq.n_frames} frames "
             f"({solved} reconstructed).", "",
             "| variant | whole edit s | keyframes | propagation | report | reconstruction | factorizations (reused) "
             "| x fair peer's reconstruction | x default |",
             "|---|---|---|---|---|---|---|---|---|"]
    d_total = median_run(runs[VARIANTS[0][0]])["total"]
    out = {"default": d_total, "fair": fair, "keyframe_peer": kpeer}
    for label, _ in variants:
        rr = runs[label]
        m = median_run(rr)  # the breakdown of the run with the median total (stages of one run add up)
        tot, kf, rep = m["total"], m["keyframes"], m["report"]
        lines.append(f"| {label} | {tot:.2f} | {kf:.2f} | {tot - kf - rep:.2f} | {rep:.2f} | {m['reconstruction']:.2f} | "
                     f"{m['factorizations']} ({m['reused']}) | **{fair / tot:.1f}x** | {tot / d_total:.2f} |")
        out[label] = tot
    out["runs"] = runs
    lines += ["", "Reconstruction peers (same rotations and handle positions, "
              f"{PEER_FRAMES} / {WEAK_FRAMES} frames timed, extrapolated to {solved}):", "",
              "| peer | reconstruction s | per frame ms |", "|---|---|---|"]
    labels = {"splu": "**fair**: scipy `splu` of uniform L_ff once; per frame local frames, rotations, rhs (numpy), solve",
              "cholespy": "**fair**: cholespy factor once; per frame as above",
              "splu solve only": "splu once; per frame only rhs (meshseq's numba kernel) and solve, rotations given",
              "cholespy solve only": "cholespy once; per frame only rhs (numba) and solve, rotations given",
              "spsolve uniform": "weak: per frame assemble uniform L + `spsolve`",
              "spsolve cotan": "weak, cotan: per frame cotan weights + assemble + `spsolve`"}
    for k, (tot, per) in pr.items():
        lines.append(f"| {labels[k]} | {tot:.2f} | {1000 * per:.1f} |")
    if kpeer is not None:
        lines.append(f"| keyframes peer: libigl `arap_precomputation` + `arap_solve` ({ed.iterations} iterations) at each of "
                     f"the {len(ed.keyframes)} keyframes | {kpeer:.2f} | - |")
    rec_d = median_run(runs[VARIANTS[0][0]])["reconstruction"]
    rec_c = median_run(runs[VARIANTS[1][0]])["reconstruction"]
    lines += ["", f"Our reconstruction stage: uniform {rec_d:.2f} s ({pr['splu'][0] / max(rec_d, 1e-9):.1f}x faster than "
              f"the splu peer), cotan {rec_c:.2f} s ({pr['spsolve cotan'][0] / max(rec_c, 1e-9):.1f}x faster than the "
              "per-frame cotan spsolve).", ""]
    return lines, out, (ed, res)


def throughput_section(ed):
    """GFlop/s of the multi-column triangular solves on the walker's uniform L_ff, against the dgemm peak."""
    n = 2048
    A = np.random.default_rng(0).normal(size=(n, n))
    A @ A
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        A @ A
        ts.append(time.perf_counter() - t0)
    peak = 2 * n**3 / min(ts) / 1e9
    sys_ = ed.system
    W = edge_weights(ed.seq.vertices[0], ed.seq.faces, "uniform").tocsr().astype(np.float64)
    L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    Lff = L[sys_.free][:, sys_.free].tocsc()
    backs = []
    if "cholespy" in available_backends():
        backs.append(("cholespy", CholeskyFactor(Lff, backend="cholespy").solve))
    nnz = None
    if "cholmod" in available_backends():
        for mode in ("simplicial", "supernodal"):
            f = CholeskyFactor(Lff, backend="cholmod", cholmod_mode=mode)
            backs.append((f"CHOLMOD {mode} (its own solve)", f._f))
            if mode == "simplicial":
                nnz = f._f.L().nnz
                # what the edit runs: CHOLMOD's factor, and from NUMBA_SOLVE_COLUMNS columns on the numba kernel
                backs.append(("**meshseq**: CHOLMOD simplicial factor, `CholeskyFactor.solve` (numba column blocks "
                              f"of {COLUMN_BLOCK} on both cores from {NUMBA_SOLVE_COLUMNS} columns)", f.solve))
    if nnz is None:
        nnz = int(3.0 * Lff.nnz)  # rough, without CHOLMOD to count the factor
    cols = [3, 87, 348, 1260]
    rows = [f"Triangular solves on the walker's uniform `L_ff` ({Lff.shape[0]} rows; nnz(L) = {nnz:,} with CHOLMOD's "
            f"ordering, the flop basis for every backend: 4 nnz(L) flops per column). Peak: numpy/OpenBLAS dgemm "
            f"{n}x{n} on both cores, {peak:.1f} GFlop/s.", "",
            "| backend | " + " | ".join(f"{k} columns ms (GFlop/s, % peak)" for k in cols) + " |",
            "|---|" + "---|" * len(cols)]
    rng = np.random.default_rng(1)
    for name, solve in backs:
        cells = []
        for k in cols:
            B = rng.normal(size=(Lff.shape[0], k))
            solve(B)
            tt = []
            for _ in range(3):
                t0 = time.perf_counter()
                solve(B)
                tt.append(time.perf_counter() - t0)
            t = statistics.median(tt)
            g = 4 * nnz * k / t / 1e9
            cells.append(f"{1000 * t:.1f} ({g:.2f}, {100 * g / peak:.0f}%)")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    # chunk sizes: frames per multi-column solve in the propagation (capped by editor.CHUNK_ENTRIES)
    from meshseq.spacetime.editor import CHUNK_ENTRIES

    cap = CHUNK_ENTRIES // (9 * ed.seq.n_vertices)
    spec = editor_to_spec(ed)
    res_c = []
    for chunk in (4, 8, 16, 32):
        kw = {"chunk_frames": chunk, "weights": "uniform"}
        tt = [timed_edit(ed.seq, spec, kw)[0]["reconstruction"] for _ in range(2)]
        res_c.append(f"{min(chunk, cap)} frames: {min(tt):.2f} s")
    rows += ["", "Walker reconstruction stage (uniform, best of 2) by frames per chunk (chunk_frames, capped at "
             f"{cap} by the memory bound): " + "; ".join(res_c) + ".", ""]
    return rows


def cli_section(horse):
    """`meshseq --version` cold and `meshseq edit` on the horse gallop tiled to 420 frames vs the library call.

    Like with like: the library side is what a library user writes for the same result -- ``meshseq.load``,
    ``edit_with_report(..., quality=True)`` as the command calls it, ``meshseq.save`` and (with ``--report``)
    ``write_report`` -- in a warm process (imports done, numba kernels loaded).  The command's side is the
    whole process: interpreter start, imports, argument parsing, the spec checked against the sequence, the
    numba kernels loaded from their cache, the same edit, the atomic output and report writes.  Interleaved
    (the order alternates per round), medians of ``BENCH_CLI_REPEAT`` (5) rounds, wall and CPU time (all
    threads; the command's via ``RUSAGE_CHILDREN``).
    """
    import resource

    from meshseq.spacetime import write_report

    exe = str(VENV_BIN / "meshseq")
    # a normal install keeps its byte-code: this sandbox sets PYTHONDONTWRITEBYTECODE, which made every command
    # compile ~100 meshseq modules from source at start-up (0.6 s under load); the first run below writes it
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([exe, "--help"], check=True, capture_output=True, env=env)
    ts = []
    for _ in range(10):
        t0 = time.perf_counter()
        subprocess.run([exe, "--version"], check=True, capture_output=True, env=env)
        ts.append(time.perf_counter() - t0)
    lines = [f"`meshseq --version` in a new process: median {statistics.median(ts):.3f} s, max {max(ts):.3f} s (10 runs).", ""]
    if horse is None:
        return lines
    seq = horse
    T = 420
    rounds = int(os.environ.get("BENCH_CLI_REPEAT", 5))
    tiled = seq.replace(vertices=np.concatenate([seq.vertices] * (T // seq.n_frames + 1))[:T], name="horse420")
    spec_path = ROOT / "examples" / "horse_gallop.toml"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = tmp / "horse420.npz"
        meshseq.save(tiled, src)

        def command(with_report):
            args = [exe, "--quiet", "edit", str(src), str(spec_path), "-o", str(tmp / "cli.npz"), "--force"]
            if with_report:
                args += ["--report", str(tmp / "cli.json")]
            r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
            subprocess.run(args, check=True, capture_output=True, env=env)
            t, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
            return t, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime

        def library(with_report):
            r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
            s = meshseq.load(src)
            o, rep = edit_with_report(s, load_spec(spec_path), report=with_report, quality=True,
                                      base_dir=str(spec_path.parent))
            meshseq.save(o, tmp / "lib.npz")
            if with_report:
                write_report(dict(rep, input=str(src), spec=str(spec_path), output=str(tmp / "lib.npz")), tmp / "lib.json")
            t, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
            return t, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime

        command(True)  # warm-up: numba cache, byte-code
        library(True)
        load0 = os.getloadavg()[0]
        runs = {(who, rep): [] for who in ("cli", "lib") for rep in (True, False)}
        for i in range(rounds):
            for with_report in (True, False):
                order = (("cli", command), ("lib", library)) if i % 2 == 0 else (("lib", library), ("cli", command))
                for who, f in order:
                    runs[who, with_report].append(f(with_report))
        load1 = os.getloadavg()[0]
        same = np.abs(meshseq.load(tmp / "cli.npz").vertices - meshseq.load(tmp / "lib.npz").vertices).max()

    def med(who, rep, k):
        return statistics.median(r[k] for r in runs[who, rep])

    lines += [f"`meshseq edit` on the horse gallop tiled to {T} frames (8431 vertices, examples/horse_gallop.toml, "
              "npz in and out, warm numba cache, byte-code written as by a normal install): the whole process against "
              "the library call in a warm process (`meshseq.load` + `edit_with_report(..., quality=True)` as the "
              "command calls it + `meshseq.save` + `write_report` with `--report`); interleaved, medians of "
              f"{rounds} rounds; load average {load0:.1f} at the start, {load1:.1f} at the end:", "",
              "| | CLI wall s | library wall s | ratio (bar <= 1.5) | CLI CPU s | library CPU s | CPU ratio |",
              "|---|---|---|---|---|---|---|"]
    for rep, name in ((True, "with `--report`"), (False, "without a report")):
        cw, lw, cc, lc = med("cli", rep, 0), med("lib", rep, 0), med("cli", rep, 1), med("lib", rep, 1)
        lines.append(f"| {name} | {cw:.2f} | {lw:.2f} | **{cw / lw:.2f}** | {cc:.2f} | {lc:.2f} | {cc / lc:.2f} |")
    lines += ["", f"CLI and library outputs differ by at most {same:.1e}.", ""]
    return lines


def main():
    md = ["## Spacetime editing (issues 4 and 15)", "",
          f"{machine()}; Cholesky backends {available_backends()}. The machine was shared with other "
          f"engineers' jobs (load average {os.getloadavg()[0]:.1f} at the start on {os.cpu_count()} cores): absolute "
          "times are inflated and noisy, ratios are within one run; every edit figure is the median of "
          f"{REPEAT} interleaved runs after a warm-up, each with a fresh `Editor` (`propagate(report=True)`: "
          "keyframe solves, propagation, report; reading the data excluded). \"propagation\" = factorization, "
          "trajectories, rotations and reconstruction. \"x fair peer\" = the fastest fair peer's reconstruction "
          "alone (factor once + every frame's solve) over our whole edit.", ""]
    summary = []
    default_walker = None
    horse_seq = None
    for case, extra in ((walker_case, [NO_REUSE]), (horse_case, []), (elephant_case, [])):
        c = case()
        if c is None:
            md += [f"({case.__name__}: data not found, skipped)", ""]
            continue
        name, seq, spec = c
        lines, out, keep = case_section(name, seq, spec, extra)
        md += lines
        if case is walker_case:
            default_walker = keep[0]
        if case is horse_case:
            horse_seq = seq
        summary.append((name.split(" (")[0], out))
        print("\n".join(lines), flush=True)
    md += ["### Bars (issue 15)", "", "| case | default whole edit s | fair peer's reconstruction s | ratio (bar >= 3) "
           "| fair peer's reconstruction + libigl ARAP keyframes s | ratio "
           "| cotan / uniform, default start (bar <= 2) | cotan / uniform, subspace start | cotan without factor reuse / uniform |",
           "|---|---|---|---|---|---|---|---|---|"]
    for nm, o in summary:
        nr = f"{o[NO_REUSE[0]] / o[VARIANTS[0][0]]:.2f}" if NO_REUSE[0] in o else "-"
        kp = o["keyframe_peer"]
        both = "- | -" if kp is None else f"{o['fair'] + kp:.2f} | **{(o['fair'] + kp) / o['default']:.2f}**"
        md.append(f"| {nm} | {o['default']:.2f} | {o['fair']:.2f} | **{o['fair'] / o['default']:.2f}** | {both} | "
                  f"**{o[VARIANTS[1][0]] / o[VARIANTS[0][0]]:.2f}** | {o[VARIANTS[3][0]] / o[VARIANTS[2][0]]:.2f} | {nr} |")
    md.append("")
    if default_walker is not None:
        md += ["### Reconstruction throughput", ""] + throughput_section(default_walker)
    md += ["The paper needed ~50 min of precomputation and 30 min of solving at the horse's 15k x 420 scale."]
    text = "\n".join(md)
    write_section("spacetime", text)
    print(text)
    cli_main(horse_seq)


def cli_main(horse_seq=None):
    """The command-line part alone (``bench_spacetime.py cli``): its own section of docs/benchmarks.md."""
    if horse_seq is None:
        c = horse_case()
        horse_seq = None if c is None else c[1]
    text = "\n".join(["## Spacetime editing through the command line (issue 15)", "",
                      f"{machine()}; load average {os.getloadavg()[0]:.1f} at the start on {os.cpu_count()} cores.", ""]
                     + cli_section(horse_seq))
    write_section("spacetime-cli", text)
    print(text)


# ----------------------------------------------------------------------------- cotan weights (issue 15 item 2)
COTAN_VARIANTS = [("uniform (default)", {}, None),
                  ("cotan (default): kept factors, CG from a close frame's factor (CHOLMOD refactor when installed)",
                   {"weights": "cotan"}, None),
                  ("cotan, batched parallel LDL factors (`linalg._ldl`; the default without CHOLMOD)",
                   {"weights": "cotan"}, {"_use_ldl": True}),
                  ("cotan: every frame its own factor (`reuse_tolerance = 0`)", {"weights": "cotan"},
                   {"reuse_tolerance": 0.0})]
#: the variant every other cotan row is compared with (max diff column)
COTAN_REFERENCE = 3


def _cotan_edit(seq, spec, kw, setup):
    ed = editor_from_spec(seq, spec, **kw)
    for k, v in (setup or {}).items():
        setattr(ed.system, k, v)
    c0, t0 = time.process_time(), time.perf_counter()
    res = ed.propagate(report=True)
    s = ed.system
    return (time.perf_counter() - t0, time.process_time() - c0, res.sequence.vertices,
            f"{s.n_factorizations} / {s.n_reused} / {s.n_pcg_iterations}")


def pcg_iterations(ed, frames=8):
    """CG iterations per frame on the cotan systems of ``frames`` in-between frames, preconditioned by one
    shared exact factor (the rest frame's cotan L_ff, or that of the frame in the middle of them), started
    from the unedited frame, stopped when a rigorous bound guarantees 1e-8 in positions:
    ``|x - x*|_inf <= |A^-1|_inf |r|_inf`` with ``|A^-1|_inf = max(A^-1 1)`` (L_ff is an M-matrix).
    Returns ``{preconditioner: [iterations]}`` (capped at 200) and the error reached against CHOLMOD."""
    from meshseq.spacetime._kernels import rhs_batch

    sys_ = ed.system
    seq = ed.seq
    todo = [t for t in range(seq.n_frames) if t not in ed.keyframes]
    pick = todo[:: max(1, len(todo) // frames)][:frames]
    D = sys_.rotations(seq.vertices[pick], ed._last_out[pick]) if hasattr(ed, "_last_out") else None
    out = {}
    mats = []
    for i, t in enumerate(pick):
        W, d, _, Lfc, _ = sys_._cotan(seq.vertices[t])
        L = (sp.diags(d) - W).tocsr()
        A = L[sys_.free][:, sys_.free].tocsc()
        Dt = D[i : i + 1] if D is not None else np.broadcast_to(np.eye(3), (1, seq.n_vertices, 3, 3))
        b = rhs_batch(W, seq.vertices[t : t + 1], np.ascontiguousarray(Dt))[:, 0][sys_.free]
        b = b - Lfc @ seq.vertices[t, sys_.constrained]
        mats.append((A, b, seq.vertices[t, sys_.free]))
    refs = {"rest frame": 0, "middle frame of the 8": pick[len(pick) // 2]}
    errs = []
    A0 = mats[0][0]
    g = CholeskyFactor(A0, backend="cholmod", cholmod_mode="simplicial")
    c0 = time.process_time()
    for A, _, _ in mats:
        g.refactor(A)
    t_ref = (time.process_time() - c0) / len(mats)
    c0 = time.process_time()
    for _, b, _ in mats:
        g.solve(b)
    t_sol = (time.process_time() - c0) / len(mats)
    for name, f in refs.items():
        W, d, _, _, _ = sys_._cotan(seq.vertices[f])
        M = CholeskyFactor(((sp.diags(d) - W).tocsr()[sys_.free][:, sys_.free]).tocsc(), backend="cholmod")
        its = []
        for A, b, x0 in mats:
            exact = CholeskyFactor(A, backend="cholmod")
            N = float(exact.solve(np.ones(A.shape[0])).max())
            x = x0.copy()
            r = b - A @ x
            z = M.solve(r)
            p = z.copy()
            rz = np.einsum("ij,ij->j", r, z)
            k = 0
            while N * np.abs(r).max() > 1e-8 and k < 200:
                q = A @ p
                a = rz / np.einsum("ij,ij->j", p, q)
                x += a * p
                r = b - A @ x if k % 10 == 9 else r - a * q
                z = M.solve(r)
                rz2 = np.einsum("ij,ij->j", r, z)
                p = z + (rz2 / rz) * p
                rz = rz2
                k += 1
            its.append(k)
            errs.append(float(np.abs(x - exact.solve(b)).max()))
        out[name] = its
    return out, max(errs), t_ref / max(t_sol, 1e-12)


def cotan_main():
    """``bench_spacetime.py cotan``: cotan against uniform weights, whole default edits, same run."""
    md = ["## Cotan weights (issue 15 item 2)", "",
          f"{machine()}; Cholesky backends {available_backends()}; load average {os.getloadavg()[0]:.1f} at the start "
          f"on {os.cpu_count()} cores (other engineers' jobs: wall times inflated, ratios within one run). Whole "
          f"`Editor.propagate(report=True)` with default settings but the weights, fresh Editor, medians of {REPEAT} "
          "interleaved runs after a warm-up; CPU = `time.process_time` of the process (both cores).", "",
          "Default cotan path: one symbolic analysis (`linalg._ldl.SymbolicLDL`: CHOLMOD's ordering, else SuperLU's "
          "minimum degree), the frames of a chunk that need their own factor factored together by a numba `L D L^T` on "
          "every core (no GIL; CHOLMOD's refactor holds it, one frame at a time: the third row), every factor "
          "kept (up to `reconstruct.KEEP_FACTOR_BYTES`, 512 MB) for frames of the same weights (a repeat, the "
          "refinement) and, for frames of close weights (`weights_close`: at most 0.1 % of the edges changing by more "
          "than 10 % of `|w| + mean |w|`; `order_frames` puts them next to each other), conjugate gradients with the "
          "frame's own matrix preconditioned by the kept factor, to 1e-10 (refactored when CG needs more than 6 "
          "iterations). Reference of the last column: the same editor with `reuse_tolerance = 0` (every frame its own "
          "factor).", "",
          "| case | variant | whole edit s | CPU s | factorizations / CG-solved / CG iterations | x uniform (wall) | x uniform (CPU) | max diff to every-frame factor |",
          "|---|---|---|---|---|---|---|---|"]
    cases = {"walker": walker_case, "horse": horse_case, "elephant": elephant_case}
    # BENCH_CASES="elephant horse": only those, in that order (the section is rewritten after each case)
    for key in os.environ.get("BENCH_CASES", "walker horse elephant").split():
        case = cases[key]
        c = case()
        if c is None:
            continue
        name, seq, spec = c
        for label, kw, solver in COTAN_VARIANTS:  # warm-up: numba caches
            _cotan_edit(seq, spec, kw, solver)
        runs = {label: [] for label, _, _ in COTAN_VARIANTS}
        outs, facs = {}, {}
        for _ in range(REPEAT):
            for label, kw, solver in COTAN_VARIANTS:
                w, cpu, out, nf = _cotan_edit(seq, spec, kw, solver)
                runs[label].append((w, cpu))
                outs[label], facs[label] = out, nf
        u_w = statistics.median(r[0] for r in runs[COTAN_VARIANTS[0][0]])
        u_c = statistics.median(r[1] for r in runs[COTAN_VARIANTS[0][0]])
        ref = outs[COTAN_VARIANTS[COTAN_REFERENCE][0]]
        for label, kw, solver in COTAN_VARIANTS:
            w = statistics.median(r[0] for r in runs[label])
            cpu = statistics.median(r[1] for r in runs[label])
            diff = "-" if "weights" not in kw else f"{np.abs(outs[label] - ref).max():.1e}"
            md.append(f"| {name.split(' (')[0]} | {label} | {w:.2f} | {cpu:.2f} | {facs[label]} | **{w / u_w:.2f}** | "
                      f"{cpu / u_c:.2f} | {diff} |")
        print("\n".join(md[-3:]), flush=True)
        if case is not walker_case and os.environ.get("BENCH_COTAN_PCG"):  # the shared-factor CG experiment
            ed = editor_from_spec(seq, spec, weights="cotan")
            res = ed.propagate(report=False)
            ed._last_out = res.sequence.vertices
            its, err, ratio = pcg_iterations(ed)
            md.append("")
            md.append(f"{name.split(' (')[0]}: preconditioned CG on 8 in-between frames' cotan systems (their own "
                      "rotations), one shared exact factor, from the unedited frame, stopped by the rigorous 1e-8 bound: "
                      + "; ".join(f"{k}: {v} iterations" for k, v in its.items())
                      + f" (largest error reached {err:.0e}; a CHOLMOD numeric refactor costs {ratio:.0f} of its "
                      "3-column solves here, CPU).")
        md.append("")
        md += ["| case | variant | whole edit s | CPU s | factorizations / CG-solved / CG iterations | x uniform (wall) | x uniform (CPU) | max diff to every-frame factor |",
               "|---|---|---|---|---|---|---|---|"]
        write_section("spacetime-cotan", "\n".join(md[:-2] if md[-2].startswith("| case") else md))
    if md[-2].startswith("| case"):
        md = md[:-2]
    text = "\n".join(md)
    write_section("spacetime-cotan", text)
    print(text)


if __name__ == "__main__":
    if sys.argv[1:] == ["cli"]:
        cli_main()
    elif sys.argv[1:] == ["cotan"]:
        cotan_main()
    else:
        main()
