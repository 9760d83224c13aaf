"""``meshseq example``: write a built-in procedural sequence (:mod:`meshseq.datasets`).

Its own module because the generators import scipy.interpolate: the other I/O commands start without it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .. import datasets
from ..core.errors import UsageError
from ..datasets.streamed import open_example
from ..io import format_for
from ..streaming import STREAM_FORMATS, stream_copy
from .cmd_io import parse_param
from .common import FormatOption, ForceOption, done, output_path, progress, resolve_output, save_output, seq_path

__all__ = ["register", "MAX_EXAMPLE_FRAMES"]

#: the longest built-in sequence ``example --frames`` makes (the 6774-vertex walker: ~0.16 GB per 1000 frames)
MAX_EXAMPLE_FRAMES = 100_000


def register(app: typer.Typer) -> None:
    """Add ``example`` to the typer app."""

    @app.command("example")
    def example_cmd(
        name: Optional[str] = typer.Argument(None, metavar="NAME", help="Built-in sequence (see --list)."),
        output: Optional[Path] = typer.Option(None, "--output", "-o", metavar="OUT", parser=seq_path,
                                             help="Output file (format by extension; - for stdout with --format)."),
        frames: Optional[int] = typer.Option(None, "--frames", help="Number of frames."),
        param: Optional[list[str]] = typer.Option(None, "--param", "-p",
                                                  help="A generator parameter key=value (repeatable)."),
        list_: bool = typer.Option(False, "--list", help="List the built-in sequences."),
        fmt: Optional[str] = FormatOption,
        subdivide: Optional[int] = typer.Option(None, "--subdivide", help="Rounds of midpoint subdivision (x4 triangles "
                                                "each); streamed to disk one chunk at a time (docs/scale.md)."),
        force: bool = ForceOption,
    ):
        """Write a built-in procedural sequence (twist_bar, cloth, walker)."""
        t0 = time.perf_counter()

        names = list(datasets.names())
        if list_:
            for n in names:
                defaults = datasets.params(n)
                print(f"{n}  " + " ".join(f"{k}={v}" for k, v in defaults.items()))
            return
        if name is None:
            raise UsageError(f"example: expected a NAME (one of {', '.join(names)})")
        if name not in names:
            raise UsageError(f"example: unknown sequence {name!r} (expected one of {', '.join(names)})")
        if output is None:
            raise UsageError("example: expected an output file, -o OUT (e.g. -o walker.npz)")
        params = dict(parse_param(p) for p in (param or ()))
        if frames is not None:
            if not 1 <= frames <= MAX_EXAMPLE_FRAMES:
                raise UsageError(f"--frames: expected a positive number of frames up to {MAX_EXAMPLE_FRAMES}, got {frames}")
            params["frames"] = frames
        output = resolve_output(output, fmt)
        target = output_path(output, force) if output != "-" else Path("-")
        kind = format_for(output, writing=True).name if output != "-" else None
        if subdivide is not None or kind == "zarr":  # streamed: frames made as the writer takes them
            seq = open_example(name, subdivide=subdivide or 0, **params)
            if kind in STREAM_FORMATS:
                with progress(f"writing {target.name}", total=seq.n_frames) as advance:
                    stream_copy(seq, output, progress=advance, overwrite=force, overwrite_hint="use --force")
            else:
                with progress(f"writing {target.name}", total=None):
                    save_output(seq.to_memory(), output, force, fmt=fmt)
        else:
            with progress(f"generating {name}", total=None):
                seq = datasets.load(name, **params)
            with progress(f"writing {target.name}", total=None):
                save_output(seq, output, force, fmt=fmt)
        done(output if output != "-" else f"- ({fmt})", seq, t0)
