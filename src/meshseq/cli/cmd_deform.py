"""``meshseq deform MESH SPEC -o OUT``: deform one mesh with an edit spec holding one keyframe.

The spec is the edit spec of ``meshseq edit`` (docs/edit-spec.md) with exactly one
keyframe at frame 0: handles, their targets and the ``[solver]`` options
(weights, keyframe_method, iterations).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import SpecError, UsageError
from .common import ForceOption, output_path, progress

__all__ = ["register", "deform_mesh"]

MESH_EXTS = (".obj", ".off", ".ply")


def deform_mesh(seq, spec):
    """Deform a one-frame sequence with a one-keyframe spec; returns ``(MeshSequence, report)``."""
    from ..spacetime import Editor, load_spec

    spec = load_spec(spec)
    if seq.n_frames != 1:
        raise UsageError(f"MESH: expected a single mesh (one frame), got {seq.n_frames} frames")
    if len(spec.keyframes) != 1:
        raise SpecError(f"expected exactly one keyframe for deform, got {len(spec.keyframes)}", key="keyframes")
    if spec.keyframes[0].frame != 0:
        raise SpecError(f"expected frame 0 (a single mesh), got {spec.keyframes[0].frame}", key="keyframes[0].frame")
    if spec.has_advanced():
        raise SpecError("advanced sections need a sequence: use meshseq edit", key="keyframes")
    res = Editor.from_spec(seq, spec).propagate()
    return res.sequence, res.report


def deform_command(
    mesh: str = typer.Argument(..., help="Input mesh (.obj, .off, .ply)."),
    spec: str = typer.Argument(..., help="Edit spec with one keyframe (frame 0)."),
    output: str = typer.Option(..., "--output", "-o", help="Output mesh."),
    report: Optional[str] = typer.Option(None, "--report", help="Write a JSON report."),
    force: bool = ForceOption,
):
    """Deform one mesh by handles (paper §2: ALS from the subspace initial guess)."""
    from .. import load, save
    from ..spacetime import load_spec, write_report

    if Path(mesh).suffix.lower() not in MESH_EXTS:
        raise UsageError(f"MESH: expected a .obj, .off or .ply mesh, got {mesh}")
    out = output_path(output, force, inputs=[mesh, spec])
    rep_path = output_path(report, force, inputs=[mesh, spec, output]) if report else None
    parsed = load_spec(spec)
    with progress(f"reading {Path(mesh).name}", total=None):
        seq = load(mesh)
    with progress("deforming", total=None):
        result, rep = deform_mesh(seq, parsed)
    save(result, out)
    if rep_path is not None:
        write_report(dict(rep, input=str(mesh), spec=str(spec), output=str(output)), rep_path)


def register(app) -> None:
    """Add ``deform`` to the typer app."""
    app.command("deform", help="Deform one mesh with handles from a one-keyframe edit spec.")(deform_command)
