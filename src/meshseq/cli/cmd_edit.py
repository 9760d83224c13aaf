"""``meshseq edit IN SPEC -o OUT``: spacetime editing of a whole sequence from an edit spec.

No algorithm here: :func:`meshseq.spacetime.edit_with_report` does the work.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import UsageError
from .common import ForceOption, UpOption, load_input, output_path, prepare_output, progress, save_output

__all__ = ["register"]


def edit_command(
    input: str = typer.Argument(..., help="Input sequence (any format meshseq reads)."),
    spec: str = typer.Argument(..., help="Edit spec (.toml or .json, see docs/edit-spec.md)."),
    output: str = typer.Option(..., "--output", "-o", help="Output sequence (format by extension)."),
    report: Optional[str] = typer.Option(None, "--report", help="Write a JSON report (errors, distortion, smoothness, times)."),
    faces: Optional[str] = typer.Option(None, "--faces", help="Mesh with the faces of a .pc2/.mdd point cache."),
    control_mesh: Optional[str] = typer.Option(
        None, "--control-mesh", help="Closed control mesh of frame 0 for the subspace keyframe start (overrides [solver] control_mesh)."),
    up: Optional[str] = UpOption,
    force: bool = ForceOption,
):
    """Edit a whole sequence at keyframes and propagate (paper §3)."""
    from ..spacetime import edit_with_report, load_spec, write_report

    out, inputs = prepare_output(output, force, input, faces, extra_inputs=[spec])
    rep_path = output_path(report, force, inputs=inputs + [Path(output)]) if report else None
    if rep_path is not None and rep_path == out:
        raise UsageError(f"--report: expected a file other than the output, got {report}")
    parsed = load_spec(spec)  # spec errors before reading a large input
    if control_mesh is not None and not Path(control_mesh).exists():
        raise UsageError(f"--control-mesh: expected an existing mesh file, got {control_mesh}")
    seq = load_input(input, faces, up=up)
    with progress("editing", total=None) as advance:
        extra = {"base_dir": str(Path(spec).resolve().parent)}
        if control_mesh is not None:
            extra["control_mesh"] = control_mesh
        result, rep = edit_with_report(seq, parsed, progress=advance, report=rep_path is not None, quality=True, **extra)
    with progress(f"writing {out.name}", total=None):
        save_output(result, out, force, inputs)
    if rep_path is not None:
        rep = dict(rep, input=str(input), spec=str(spec), output=str(output))
        write_report(rep, rep_path)
    print_quality(rep)


def print_quality(rep: dict) -> None:
    """The short quality table and a ``warning:`` line per problem, on stderr (silent with ``-q``)."""
    import sys

    from ..spacetime.quality import summary_lines
    from .common import state

    q = rep.get("quality")
    if not q or state.quiet:
        return
    for line in summary_lines(q):
        print(line, file=sys.stderr)
    fo = q["folded_faces"]
    if fo["max"]:
        worst = int(max(range(len(fo["per_frame"])), key=lambda t: fo["per_frame"][t]))
        print(f"warning: the edit folds triangles (normal against the input's) on {len(fo['frames'])} frame(s), "
              f"at most {fo['max']} (frame {worst}); more ALS iterations help: [solver] refine_iterations = 5 "
              "(between keyframes) or iterations = 30 (at keyframes), see docs/edit-spec.md \"Folds\"", file=sys.stderr)
    v = q["volume_ratio"]
    if v["min"] < 0.97 or v["max"] > 1.03:
        print(f"warning: the volume changes by more than 3 % (ratio {v['min']:.3f} .. {v['max']:.3f}, "
              f"frame {v['worst_frame']})", file=sys.stderr)


def register(app) -> None:
    """Add ``edit`` to the typer app."""
    app.command("edit", help="Edit a whole sequence from an edit spec (keyframes, handles) and propagate.")(edit_command)
