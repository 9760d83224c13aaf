"""``meshseq correspond SRC TGT --markers M -o map.npz``: a surface map from a source mesh onto a target.

No algorithm here: :func:`meshseq.correspond.correspond` registers the source onto the target (markers
plus closest points), maps every source vertex to a target triangle and barycentric coordinates, and
repairs the folds (``--repair``).
``--remeshed`` also writes the target sequence resampled on the source connectivity (every frame).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..core._fileutil import write_json
from ..core.errors import UsageError
from ..correspond import correspond, read_markers, resample
from ..correspond.injective import RESTART_ROUNDS
from ..correspond.injective import ROUNDS as SURFACE_ROUNDS
from ..correspond.surface_map import REPAIRS, UNTANGLE_ROUNDS
from ..io import files_read
from .common import ForceOption, load_input, output_path, prepare_output, progress, save_output, state

__all__ = ["register", "correspond_command"]


def correspond_command(
    source: str = typer.Argument(..., help="Source sequence or mesh (its connectivity is kept)."),
    target: str = typer.Argument(..., help="Target sequence or mesh (any connectivity)."),
    markers: str = typer.Option(..., "--markers", "-m", help="Marker file (.toml or .json): name = [source vertex, target vertex]."),
    output: str = typer.Option(..., "--output", "-o", help="The surface map (.npz)."),
    remeshed: Optional[str] = typer.Option(None, "--remeshed", help="Also write the target resampled on the source connectivity (every frame)."),
    frame: int = typer.Option(0, "--frame", help="Register this source frame ..."),
    target_frame: Optional[int] = typer.Option(None, "--target-frame", help="... onto this target frame (default: --frame)."),
    no_motion: bool = typer.Option(False, "--no-motion", help="Do not use the motion of sequences of equal length (frames corresponding in time)."),
    repair: str = typer.Option("surface", "--repair", help="Fold repair after the projection: 'surface' (tangential smoothing, then the global untangling on the target surface; the default), 'smooth' (the smoothing alone) or 'none'."),
    repair_rounds: int = typer.Option(UNTANGLE_ROUNDS, "--repair-rounds", min=0, help="Rounds of the tangential smoothing (0: none)."),
    surface_rounds: Optional[int] = typer.Option(None, "--surface-rounds", min=0, help=f"Outer rounds of the surface untangling (default {SURFACE_ROUNDS}; it stops once no fold is left)."),
    restart_rounds: int = typer.Option(RESTART_ROUNDS, "--restart-rounds", min=0, help="Rounds of the surface untangling's restart from its best map (fresh barrier, no edge cap; the folds, the chords beyond 1.8 % of the diagonal and 8 rings around them move; 0: none)."),
    all_frames: bool = typer.Option(False, "--all-frames", help="Also untangle the map in every other target frame, where the target bends under it (slower: a few more rounds over all frames)."),
    report: Optional[str] = typer.Option(None, "--report", help="Also write the measurements as JSON."),
    force: bool = ForceOption,
):
    """Correspondence between meshes of different connectivity (paper §4.5's compatible remeshing)."""
    if not output.lower().endswith(".npz"):
        raise UsageError(f"--output: expected a .npz file for the surface map, got {output}")
    reads = list(files_read(source)) + list(files_read(target)) + [Path(markers)]
    out = output_path(output, force, inputs=reads)
    rem = prepare_output(remeshed, force, target, extra_inputs=[source, markers, output])[0] if remeshed else None
    rep_path = output_path(report, force, inputs=reads) if report else None
    if repair not in REPAIRS:
        raise UsageError(f"--repair: expected one of {', '.join(REPAIRS)}, got {repair!r}")
    m = read_markers(markers)
    src = load_input(source)
    tgt = load_input(target)
    with progress("registering", total=None):
        smap = correspond(src, tgt, m, frame=frame, target_frame=target_frame, motion=not no_motion,
                          untangle_rounds=repair_rounds, repair=repair, surface_rounds=surface_rounds,
                          all_frames=all_frames, restart_rounds=restart_rounds)
    smap.save(out)
    if rem is not None:
        save_output(resample(tgt, smap), rem, force, inputs=reads)
    r = smap.report
    if not state.quiet:
        reg = r["registration"][-1]
        print(f"{out}: {r['source_vertices']} source vertices on a {r['target_vertices']}-vertex target, "
              f"{r['markers']} markers, {r['seconds']:.1f} s")
        print(f"  registration residual mean {reg['mean']:.2e}, max {reg['max']:.2e} (of the diagonal); "
              f"marker error max {r['marker_error']['max']:.1e}; folds {r['folds']}"
              + (f" ({r['folds_projected']} before the fold repair)" if r.get("folds_projected", r["folds"]) != r["folds"] else ""))
        ff = r.get("folds_frames")
        if ff and ff["max"] != r["folds"]:
            print(f"  folds over the target's {len(tgt.vertices)} frames: at most {ff['max']} (frame {ff['frame']})")
        if r.get("fold_clusters"):
            where = ", ".join(f"{c['faces']} near source vertex {c['vertex']} ({c['marker']})" for c in r["fold_clusters"][:3])
            print(f"  largest fold groups: {where}; markers placed there are the remedy")
    if rep_path is not None:
        write_json(r, rep_path)


def register(app) -> None:
    """Add ``correspond`` to the typer app."""
    app.command("correspond", help="Map a source mesh onto a target of other connectivity (markers + registration); "
                                   "optionally resample the target sequence.")(correspond_command)
