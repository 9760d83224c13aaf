"""``meshseq deform MESH SPEC -o OUT``: deform one mesh with an edit spec holding one keyframe.

The spec is the edit spec of ``meshseq edit`` (docs/edit-spec.md) with exactly one
keyframe at frame 0: handles, their targets and the ``[solver]`` options
(weights, keyframe_method, iterations).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from .common import ForceOption, load_input, output_path, prepare_output, progress, save_output

__all__ = ["register"]

MESH_EXTS = (".obj", ".off", ".ply")


def deform_command(
    mesh: str = typer.Argument(..., help="Input mesh (.obj, .off, .ply)."),
    spec: str = typer.Argument(..., help="Edit spec with one keyframe (frame 0)."),
    output: str = typer.Option(..., "--output", "-o", help="Output mesh."),
    report: Optional[str] = typer.Option(None, "--report", help="Write a JSON report."),
    force: bool = ForceOption,
):
    """Deform one mesh by handles (paper §2: ALS from the subspace initial guess)."""
    from ..spacetime import deform_mesh, load_spec, write_report

    if Path(mesh).suffix.lower() not in MESH_EXTS:
        raise UsageError(f"MESH: expected a .obj, .off or .ply mesh, got {mesh}")
    out, inputs = prepare_output(output, force, mesh, extra_inputs=[spec])
    rep_path = output_path(report, force, inputs=inputs + [Path(output)]) if report else None
    parsed = load_spec(spec)
    seq = load_input(mesh)
    with progress("deforming", total=None):
        result, rep = deform_mesh(seq, parsed)
    save_output(result, out, force, inputs)
    if rep_path is not None:
        write_report(dict(rep, input=str(mesh), spec=str(spec), output=str(output)), rep_path)


def register(app) -> None:
    """Add ``deform`` to the typer app."""
    app.command("deform", help="Deform one mesh with handles from a one-keyframe edit spec.")(deform_command)
