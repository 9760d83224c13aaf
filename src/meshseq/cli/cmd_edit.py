"""``meshseq edit IN SPEC -o OUT``: spacetime editing of a whole sequence from an edit spec.

No algorithm here: :func:`meshseq.spacetime.edit_with_report` does the work.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Optional

import typer

from ..core.errors import UsageError
from .common import (ForceOption, FormatOption, UpOption, done, load_input, prepare_output, progress, report_output,
                     resolve_output, save_output, seq_path, spec_file)

__all__ = ["register"]


def edit_command(
    input: Path = typer.Argument(..., metavar="IN", parser=seq_path,
                                 help="Input sequence (any format meshseq reads; - for stdin)."),
    spec: Path = typer.Argument(..., help="Edit spec (.toml or .json, see docs/edit-spec.md)."),
    output: Path = typer.Option(..., "--output", "-o", metavar="OUT", parser=seq_path,
                               help="Output sequence (format by extension; - for stdout with --format)."),
    report: Optional[Path] = typer.Option(None, "--report", help="Write a JSON report (errors, distortion, smoothness, times)."),
    faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh with the faces of a .pc2/.mdd point cache."),
    fmt: Optional[str] = FormatOption,
    control_mesh: Optional[Path] = typer.Option(
        None, "--control-mesh", help="Closed control mesh of frame 0 for the subspace keyframe start (overrides [solver] control_mesh)."),
    up: Optional[str] = UpOption,
    stream: bool = typer.Option(False, "--stream", help="Read, solve and write chunk by chunk (memory bounded by a chunk; "
                                "output .zarr/.pc2/.mdd/OBJ sequence; see docs/scale.md)."),
    chunk_frames: Optional[int] = typer.Option(None, "--chunk-frames", help="Frames per chunk with --stream."),
    resume: bool = typer.Option(False, "--resume", help="With --stream to a .zarr output: continue a killed or "
                                "interrupted run from its last committed chunk."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="With --stream: run the per-frame stage on a "
                                          "Dask LocalCluster of N worker processes (pip install 'meshseq[dask]')."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", envvar="MESHSEQ_SCHEDULER", help="With --stream: run "
                                            "the per-frame stage on the Dask cluster at this address (tcp://host:8786)."),
    force: bool = ForceOption,
):
    """Edit a whole sequence at keyframes and propagate (paper §3)."""
    t0 = time.perf_counter()
    output = resolve_output(output, fmt)
    faces = None if faces is None else str(faces)
    out, inputs = prepare_output(output, force, input, faces, extra_inputs=[spec, control_mesh])
    rep_path = report_output(report, output, force, inputs)
    # the input is read on a second thread while this one imports the solver and parses the spec: file reads,
    # zlib's CRC and numpy's checks release the GIL, so on an idle core the read costs no wall time
    reading = None if stream else InBackground(load_input, input, faces, up=up)

    from ..pipeline import edit_with_report
    from ..spacetime import write_report
    from ..spec import load_spec
    from ..spec.models import check_spec_against

    parsed = load_spec(spec)  # a spec error is reported at once, whatever the input's size
    if control_mesh is not None and not Path(control_mesh).exists():
        raise UsageError(f"--control-mesh: expected an existing mesh file, got {control_mesh}")
    if (resume or workers is not None or scheduler is not None) and not stream:
        raise UsageError("--resume, --workers and --scheduler go with --stream")
    if stream:
        rep = stream_edit_cli(input, parsed, out, faces=faces, up=up, chunk_frames=chunk_frames, force=force,
                              inputs=inputs, resume=resume, workers=workers, scheduler=scheduler)
        if rep_path is not None:
            write_report(dict(rep, input=str(input), spec=str(spec), output=str(output)), rep_path)
        return
    seq = reading.result()
    with spec_file(spec):
        check_spec_against(parsed, seq, str(spec))
        with progress("editing", total=None) as advance:
            extra = {"base_dir": str(Path(spec).resolve().parent)}
            if control_mesh is not None:
                extra["control_mesh"] = str(control_mesh)
            result, rep = edit_with_report(seq, parsed, progress=advance, report=rep_path is not None, quality=True,
                                           **extra)
    with progress(f"writing {out.name}", total=None):
        save_output(result, output, force, inputs, fmt)
    if rep_path is not None:
        rep = dict(rep, input=str(input), spec=str(spec), output=str(output))
        write_report(rep, rep_path)
    print_quality(rep)
    done(output, result, t0, f" (report {rep_path})" if rep_path is not None else "")


class InBackground:
    """``fn(*args, **kwargs)`` on a daemon thread, started at once; :meth:`result` waits for it and returns its
    value or raises its exception in the caller's thread.  Left unasked (an error raised meanwhile), it ends
    with the process."""

    def __init__(self, fn, *args, **kwargs):
        self._value = self._error = None
        self._thread = threading.Thread(target=self._run, args=(fn, args, kwargs), daemon=True,
                                        name=f"meshseq-{getattr(fn, '__name__', 'task')}")
        self._thread.start()

    def _run(self, fn, args, kwargs):
        try:
            self._value = fn(*args, **kwargs)
        except BaseException as e:  # noqa: BLE001 -- handed to the caller by result()
            self._error = e

    def result(self):
        self._thread.join()
        if self._error is not None:
            error, self._error = self._error, None
            raise error
        return self._value


def stream_edit_cli(inp, spec, out, faces=None, up=None, chunk_frames=None, force: bool = False, inputs=(),
                    resume: bool = False, workers=None, scheduler=None) -> dict:
    """``meshseq edit --stream``: :func:`meshseq.spec.stream.stream_edit` with a progress line (frames,
    rate, ETA) per chunk on stderr."""
    import sys

    from ..spec.stream import eta_line, stream_edit
    from ..streaming import open_sequence
    from .common import is_point_cache, state

    faces = faces if is_point_cache(inp) else None
    src = str(inp)
    if up is not None:
        src = open_sequence(inp, faces=faces).replace(up=up)
        if workers is not None or scheduler is not None:
            raise UsageError("--up with --workers/--scheduler: convert the input with its up axis first")
    began = []

    def show(done, total, seconds):
        if not began:
            began.append(done)
        elif not state.quiet:
            print(eta_line(done, total, seconds, start=began[0]), file=sys.stderr, flush=True)

    return stream_edit(src, spec, out, chunk_frames=chunk_frames, progress=show, overwrite=force, inputs=inputs,
                       overwrite_hint="use --force", resume=resume, workers=workers, scheduler=scheduler, faces=faces)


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
    fb = fo.get("beyond_input", fo)  # folds on triangles the input itself does not turn over nearby
    if fb["max"]:
        worst = int(max(range(len(fb["per_frame"])), key=lambda t: fb["per_frame"][t]))
        print(f"warning: the edit folds triangles (normal against the input's, where the input does not flip "
              f"them itself) on {len(fb['frames'])} frame(s), at most {fb['max']} (frame {worst}) after the solver's "
              "fold repair; a smaller edit or a larger handle spreads the bend, see docs/edit-spec.md "
              "\"Folds\"", file=sys.stderr)
    v = q["volume_ratio"]
    if v["min"] < 0.97 or v["max"] > 1.03:
        print(f"warning: the volume changes by more than 3 % (ratio {v['min']:.3f} .. {v['max']:.3f}, "
              f"frame {v['worst_frame']})", file=sys.stderr)


def register(app) -> None:
    """Add ``edit`` to the typer app."""
    app.command("edit", help="Edit a whole sequence from an edit spec (keyframes, handles) and propagate.")(edit_command)
