"""``meshseq footprints IN --handles …``: list the footprints (planted intervals) of foot handles.

No algorithm here: :func:`meshseq.advanced.footprints.detect_footprints` does the work.
Prints a table (handle, footprint, frames, length, position) and optionally writes JSON.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import typer

from ..modes.footprints import detect_all
from ..core._fileutil import write_json
from ..core.errors import UsageError
from ..io import files_read
from ..spacetime.handles import select_handles
from ..spec.models import load_spec
from .common import ForceOption, UpOption, done, load_input, output_path, progress, seq_path, spec_file, state

__all__ = ["register", "footprints_report"]


def _handles(seq, names: list[str], spec: Optional[str]) -> dict:
    """Handle name -> vertex ids from ``--spec`` handles or the sequence's groups."""
    if spec is not None:
        table = select_handles(load_spec(spec).handles, seq)
    else:
        table = dict(seq.groups)
    if not names:
        names = [n for n in table if n.startswith("foot")]
        if not names:
            have = ", ".join(sorted(table)) or "none"
            raise UsageError(f"--handles: expected handle names (no foot_* groups to default to; have: {have})")
    out = {}
    for n in names:
        if n not in table:
            have = ", ".join(sorted(table)) or "none"
            src = "the spec's handles" if spec else "the sequence's groups"
            raise UsageError(f"--handles: unknown handle {n!r} (expected one of {src}: {have})")
        out[n] = table[n]
    return out


def footprints_report(seq, handles: dict, speed_threshold: float, min_frames: int, merge_gap: int) -> dict:
    """JSON-ready footprints of ``handles`` on ``seq``."""
    fps = detect_all(seq, handles, speed_threshold=speed_threshold, min_frames=min_frames, merge_gap=merge_gap)
    return {
        "sequence": seq.name,
        "frames": seq.n_frames,
        "diagonal": seq.diagonal,
        "speed_threshold": speed_threshold,
        "min_frames": min_frames,
        "merge_gap": merge_gap,
        "footprints": {n: [f.to_dict() for f in v] for n, v in fps.items()},
    }


def footprints_command(
    input: Path = typer.Argument(..., metavar="IN", parser=seq_path, help="Input sequence (any format meshseq reads; - for stdin)."),
    handles: Optional[List[str]] = typer.Option(None, "--handles", "-H",
                                                help="Foot handles (group names, or names in --spec); comma-separated or repeated. Default: the foot_* groups."),
    spec: Optional[Path] = typer.Option(None, "--spec", help="Take handle definitions from this edit spec."),
    json_out: Optional[Path] = typer.Option(None, "--json", "--output", "-o", help="Also write the footprints as JSON."),
    threshold: float = typer.Option(0.001, "--threshold", help="Speed threshold per frame, relative to the bounding-box diagonal."),
    min_frames: int = typer.Option(3, "--min-frames", help="Shortest footprint kept."),
    merge_gap: int = typer.Option(1, "--merge-gap", help="Longest moving run bridged inside a footprint."),
    faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh with the faces of a .pc2/.mdd point cache."),
    up: Optional[str] = UpOption,
    force: bool = ForceOption,
):
    """Detect footprints: intervals where a handle stays planted (paper §4.1)."""

    if not threshold > 0:
        raise UsageError(f"--threshold: expected a positive number, got {threshold}")
    if min_frames < 1:
        raise UsageError(f"--min-frames: expected at least 1, got {min_frames}")
    if merge_gap < 0:
        raise UsageError(f"--merge-gap: expected 0 or more, got {merge_gap}")
    t0 = time.perf_counter()
    faces = None if faces is None else str(faces)
    inputs = (list(files_read(input, faces)) if input != "-" else []) + ([spec] if spec else [])
    out = output_path(json_out, force, inputs=inputs) if json_out else None
    seq = load_input(input, faces, up=up)
    names = [n.strip() for h in (handles or []) for n in h.split(",") if n.strip()]
    with spec_file(spec):
        table = _handles(seq, names, spec)
    with progress("detecting footprints", total=None):
        rep = footprints_report(seq, table, threshold, min_frames, merge_gap)
    if not state.quiet:
        _print_table(rep)
    if out is not None:
        write_json(rep, out)
        n = sum(len(v) for v in rep["footprints"].values())
        done(f"{out}: {n} footprint{'s' if n != 1 else ''} of {len(rep['footprints'])} handle(s)", t0=t0)


def _print_table(rep: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"footprints of {rep['sequence'] or 'input'} ({rep['frames']} frames)")
    for col in ("handle", "#", "frames", "length", "position"):
        t.add_column(col, justify="right" if col in ("#", "length") else "left")
    for name, fps in rep["footprints"].items():
        if not fps:
            t.add_row(name, "-", "none", "0", "")
        for i, f in enumerate(fps):
            pos = ", ".join(f"{(x if abs(x) > 1e-12 else 0.0):.4g}" for x in f["position"])
            t.add_row(name, str(i), f"{f['start']}–{f['end']}", str(f["frames"]), f"({pos})")
    Console().print(t)


def register(app) -> None:
    """Add ``footprints`` to the typer app."""
    app.command("footprints", help="List the footprints (planted intervals) of foot handles as a table and JSON.")(
        footprints_command)
