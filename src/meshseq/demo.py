"""The flagship demo: path editing onto a curve plus footprints projected onto stairs (paper Figs. 1 and 6).

Run ``python -m meshseq.demo --out out/`` (what ``make demo`` calls), or call
:func:`run_demo` from Python.  On the built-in walker (four legs, ≥ 10k
triangles, walking along +X with planted feet) it

1. makes the walk follow a curve to the left (:mod:`meshseq.advanced.path`),
2. projects every footprint onto a flight of stairs, the body climbing with
   the feet (:mod:`meshseq.advanced.planting`),
3. solves the whole sequence once with every footprint frame as a keyframe,

and writes into the output folder:

- ``walker_fig1.npz`` and ``walker_fig1.pc2`` + ``walker_fig1.obj``: the edited sequence;
- ``walker_fig1_report.json``: the solver report plus contact and foot-skate figures;
- ``walker_fig1_compare.mp4``: original and edited side by side (with the stairs);
- ``walker_fig1_filmstrip.png``: a before/after filmstrip;
- ``walker_fig1_spec.toml``: the edit spec, to rerun with ``meshseq edit``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import datasets, render
from .core._fileutil import atomic_path, check_output
from .core.errors import MeshseqError
from .core.sequence import MeshSequence
from .io import save
from .modes.footprints import handle_trajectory, make_terrain
from .modes.path import GroundPath
from .spec import dumps_toml
from .spec import run_sections as apply

__all__ = ["DEMO_SPEC", "run_demo", "main", "with_terrain"]

FEET = ["foot_fl", "foot_fr", "foot_hl", "foot_hr"]

#: the demo's edit spec (a plain dict; ``meshseq edit`` reads the same as TOML)
DEMO_SPEC = {
    "version": 1,
    "solver": {"iterations": 3},
    "handles": {n: {"group": n} for n in FEET + ["body"]},
    "path": {
        "points": [[0.0, 0.0], [0.6, 0.0], [1.1, 0.2], [1.45, 0.55], [1.6, 1.0]],
        "feet": FEET,
        "timing": "keep_speed",
        "hold": ["body"],
    },
    "footprints": {
        "handles": FEET,
        "body": "follow",
        "terrain_mode": "project",
        "terrain": {"kind": "stairs", "step_height": 0.1, "step_depth": 0.45, "start": 0.9,
                    "direction": [1.0, 0.0, 0.0]},
    },
}


def with_terrain(seq, terrain, lo, hi, resolution: int = 96):
    """A copy of ``seq`` with the terrain's mesh over the ground box ``lo``–``hi`` added (for rendering only)."""
    V, F = terrain.to_mesh(lo, hi, resolution)
    n = seq.n_vertices
    Vs = np.concatenate([seq.vertices, np.broadcast_to(V, (seq.n_frames,) + V.shape)], axis=1)
    return MeshSequence(Vs, np.concatenate([seq.faces, F + n]), fps=seq.fps, name=seq.name)


def _feet_box(seqs, margin: float):
    P = np.concatenate([s.vertices[:, np.concatenate([s.groups[n] for n in FEET])].reshape(-1, 3) for s in seqs])
    return P.min(0) - margin, P.max(0) + margin


def _contact_figures(seq, out, report, terrain) -> dict:
    """Worst sole-to-terrain gap and worst foot drift inside footprints, relative to the diagonal."""
    u = terrain.u
    gap = skate = 0.0
    for n, fps in report["footprints"].items():
        ids = seq.groups[n]
        for f in fps:
            a, b = f["start"], f["end"]
            c, _ = handle_trajectory(out.vertices[a:b + 1], ids)
            skate = max(skate, float(np.linalg.norm(c - c.mean(0), axis=1).max()))
            P = out.vertices[a:b + 1, ids].reshape(-1, 3)
            h = (P @ u - terrain.height(P)).reshape(b - a + 1, -1).min(1)
            gap = max(gap, float(np.abs(h).max()))
    d = seq.diagonal
    return {"max_sole_gap": gap, "max_sole_gap_rel": gap / d, "max_foot_skate": skate, "max_foot_skate_rel": skate / d}


def _path_figures(out, spec) -> dict:
    curve = GroundPath.fit(np.asarray(spec["path"]["points"], float), up=spec["path"].get("up", "+Y"))
    dist = curve.distance(out.vertices.mean(1))
    return {"path_length": curve.length, "max_centroid_distance": float(dist.max()),
            "max_centroid_distance_rel": float(dist.max() / curve.length)}


def run_demo(out_dir="out", frames: int = 72, resolution: float = 1.0, size=(400, 304), video: bool = True,
             force: bool = True, log=print) -> dict:
    """Run the flagship demo and write its outputs.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    frames : int
        Walker frames (30 fps).
    resolution : float
        Walker mesh resolution (1.0: about 6k vertices, 12k triangles).
    size : (int, int)
        One render panel in pixels.
    video : bool
        Write the MP4 (the filmstrip is always written).
    force : bool
        Replace existing outputs.
    log : callable
        Progress lines (``print`` by default).

    Returns
    -------
    dict
        The report written to ``walker_fig1_report.json``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / "walker_fig1"
    paths = {k: Path(f"{stem}{s}") for k, s in [("npz", ".npz"), ("pc2", ".pc2"), ("obj", ".obj"),
                                                  ("report", "_report.json"), ("mp4", "_compare.mp4"),
                                                  ("png", "_filmstrip.png"), ("spec", "_spec.toml")]}
    for p in paths.values():
        check_output(p, force=force, hint="drop --no-force")
    t0 = time.perf_counter()
    seq = datasets.load("walker", frames=frames, resolution=resolution)
    log(f"walker: {seq.n_frames} frames, {seq.n_vertices} vertices, {seq.n_faces} triangles")
    t1 = time.perf_counter()
    edited, report = apply(seq, DEMO_SPEC)
    t2 = time.perf_counter()
    log(f"path + stairs edit: {t2 - t1:.1f} s ({report['advanced_keyframes']} keyframes)")
    terrain = make_terrain(DEMO_SPEC["footprints"]["terrain"])
    figures = {**_contact_figures(seq, edited, report, terrain), **_path_figures(edited, DEMO_SPEC)}
    edited = edited.replace(name="walker_fig1")
    save(edited, paths["npz"])
    save(edited, paths["pc2"])  # writes walker_fig1.obj (frame 0, the faces) beside it
    with atomic_path(paths["spec"]) as tmp:
        Path(tmp).write_text("# the flagship demo's edit spec: meshseq edit walker.npz walker_fig1_spec.toml -o ...\n"
                             + dumps_toml(DEMO_SPEC), encoding="utf-8")
    t3 = time.perf_counter()
    lo, hi = _feet_box([seq, edited], margin=0.35)
    a, b = with_terrain(seq, terrain, lo, hi), with_terrain(edited, terrain, lo, hi)
    blo, bhi = render.camera.union_bbox([seq, edited, a[:1]])
    cam = render.fit_camera(blo, bhi, aspect=size[0] / size[1])
    picks = [int(round(x)) for x in np.linspace(0, seq.n_frames - 1, 6)]
    labels = ("original", "path + stairs")
    render.compare(a, b, paths["png"], frames=picks, size=size, labels=labels, camera=cam)
    if video:
        render.compare(a, b, paths["mp4"], size=size, labels=labels, camera=cam)
    t4 = time.perf_counter()
    log(f"render: {t4 - t3:.1f} s")
    full = {
        "demo": "path editing onto a curve + footprints projected onto stairs (paper Figs. 1 and 6)",
        "spec": DEMO_SPEC,
        "figures": figures,
        "seconds": {"walker": t1 - t0, "edit": t2 - t1, "write": t3 - t2, "render": t4 - t3, "total": t4 - t0},
        "outputs": {k: str(v) for k, v in paths.items() if k != "mp4" or video},
        "report": report,
    }
    with atomic_path(paths["report"]) as tmp:
        Path(tmp).write_text(json.dumps(full, indent=1, default=float) + "\n", encoding="utf-8")
    log(f"sole gap {figures['max_sole_gap_rel']:.1e} x diagonal, foot skate {figures['max_foot_skate_rel']:.1e} "
        f"x diagonal, centroid path within {100 * figures['max_centroid_distance_rel']:.2f} % of the curve length")
    log(f"outputs in {out_dir}/ ({t4 - t0:.1f} s)")
    return full


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m meshseq.demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", help="output folder (default: out)")
    ap.add_argument("--frames", type=int, default=72, help="walker frames (default: 72)")
    ap.add_argument("--resolution", type=float, default=1.0, help="walker mesh resolution (default: 1.0)")
    ap.add_argument("--no-video", action="store_true", help="skip the MP4")
    ap.add_argument("--no-force", action="store_true", help="refuse to replace existing outputs")
    a = ap.parse_args(argv)
    try:
        run_demo(a.out, a.frames, a.resolution, video=not a.no_video, force=not a.no_force)
    except MeshseqError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
