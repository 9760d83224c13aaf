"""``meshseq edit IN SPEC -o OUT``: spacetime editing of a whole sequence from an edit spec.

No algorithm here: :func:`meshseq.spacetime.edit_with_report` does the work.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from .common import ForceOption, load_input, output_path, prepare_output, progress, save_output

__all__ = ["register"]


def edit_command(
    input: str = typer.Argument(..., help="Input sequence (any format meshseq reads)."),
    spec: str = typer.Argument(..., help="Edit spec (.toml or .json, see docs/edit-spec.md)."),
    output: str = typer.Option(..., "--output", "-o", help="Output sequence (format by extension)."),
    report: Optional[str] = typer.Option(None, "--report", help="Write a JSON report (errors, distortion, smoothness, times)."),
    faces: Optional[str] = typer.Option(None, "--faces", help="Mesh with the faces of a .pc2/.mdd point cache."),
    force: bool = ForceOption,
):
    """Edit a whole sequence at keyframes and propagate (paper §3)."""
    from ..spacetime import edit_with_report, load_spec, write_report

    out, inputs = prepare_output(output, force, input, faces, extra_inputs=[spec])
    rep_path = output_path(report, force, inputs=inputs + [Path(output)]) if report else None
    if rep_path is not None and rep_path == out:
        raise UsageError(f"--report: expected a file other than the output, got {report}")
    parsed = load_spec(spec)  # spec errors before reading a large input
    seq = load_input(input, faces)
    with progress("editing", total=None) as advance:
        extra = {"base_dir": str(Path(spec).resolve().parent)} if parsed.has_advanced() else {}
        result, rep = edit_with_report(seq, parsed, progress=advance, report=rep_path is not None, **extra)
    with progress(f"writing {out.name}", total=None):
        save_output(result, out, force, inputs)
    if rep_path is not None:
        rep = dict(rep, input=str(input), spec=str(spec), output=str(output))
        write_report(rep, rep_path)


def register(app) -> None:
    """Add ``edit`` to the typer app."""
    app.command("edit", help="Edit a whole sequence from an edit spec (keyframes, handles) and propagate.")(edit_command)
