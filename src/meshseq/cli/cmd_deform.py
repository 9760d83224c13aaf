"""``meshseq deform MESH SPEC -o OUT``: deform one mesh with an edit spec holding one keyframe.

The spec is the edit spec of ``meshseq edit`` (docs/edit-spec.md) with exactly one
keyframe at frame 0: handles, their targets and the ``[solver]`` options
(weights, keyframe_method, iterations).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from ..core.errors import UsageError
from .common import (ForceOption, done, load_input, prepare_output, progress, report_output, resolve_output,
                     save_output, seq_path, spec_file)

__all__ = ["register"]

MESH_EXTS = (".obj", ".off", ".ply")


def deform_command(
    mesh: Path = typer.Argument(..., help="Input mesh (.obj, .off, .ply)."),
    spec: Path = typer.Argument(..., help="Edit spec with one keyframe (frame 0)."),
    output: Path = typer.Option(..., "--output", "-o", metavar="OUT", parser=seq_path, help="Output mesh."),
    report: Optional[Path] = typer.Option(None, "--report", help="Write a JSON report."),
    force: bool = ForceOption,
):
    """Deform one mesh by handles (paper §2: ALS from the subspace initial guess)."""
    from ..spacetime import write_report
    from ..spec import deform_mesh, load_spec
    from ..spec.single import check_single
    from ..spec.models import check_spec_against

    t0 = time.perf_counter()
    if mesh.suffix.lower() not in MESH_EXTS:
        raise UsageError(f"MESH: expected a .obj, .off or .ply mesh, got {mesh}")
    output = resolve_output(output)
    out, inputs = prepare_output(output, force, str(mesh), extra_inputs=[spec])
    rep_path = report_output(report, output, force, inputs)
    parsed = load_spec(spec)
    seq = load_input(str(mesh))
    with spec_file(spec):
        check_single(parsed, seq)
        check_spec_against(parsed, seq, str(spec))
        with progress("deforming", total=None):
            result, rep = deform_mesh(seq, parsed)
    save_output(result, out, force, inputs)
    if rep_path is not None:
        write_report(dict(rep, input=str(mesh), spec=str(spec), output=str(output)), rep_path)
    done(output, result, t0, f" (report {rep_path})" if rep_path is not None else "")


def register(app) -> None:
    """Add ``deform`` to the typer app."""
    app.command("deform", help="Deform one mesh with handles from a one-keyframe edit spec.")(deform_command)
