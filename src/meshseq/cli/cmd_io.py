"""I/O commands: ``info``, ``convert`` and ``render`` (``example`` is :mod:`meshseq.cli.cmd_example`).

They hold no algorithms: reading and writing is :mod:`meshseq.io`, pictures are
:mod:`meshseq.render`.  Every output goes through a check (no overwrite
without ``--force``, never an input: :func:`meshseq.io.files_read` lists what
a read touches) before any work, and is written atomically.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from .. import render
from ..core._fileutil import dumps_json, write_json
from ..core.errors import UsageError
from ..io import files_read, format_for
from .common import (ForceOption, FormatOption, UpOption, check_fps, done, is_point_cache, load_input, output_path,
                     prepare_output, progress, resolve_output, save_output, seq_path, state)

__all__ = ["register", "sequence_info", "parse_param", "format_name"]

def format_name(path) -> str:
    """A human name of the format of ``path`` (from :func:`meshseq.io.format_for`)."""
    fmt = format_for(path)
    return f"{fmt.name}: {fmt.description}"


def _frames(n: int) -> str:
    return f"{n} frame" + ("" if n == 1 else "s")


def sequence_info(seq, path=None, warnings_seen=()) -> dict:
    """What ``meshseq info`` prints: :meth:`MeshSequence.summary` plus where it came from.

    Parameters
    ----------
    seq : MeshSequence
    path : str, optional
        Where it came from (for ``path`` and ``format``).
    warnings_seen : sequence of str
        Reader warnings to pass on.
    """
    return {
        "path": None if path is None else str(path),
        "format": None if path is None else ("stdin" if str(path) == "-" else format_name(path)),
        **seq.summary(),
        "warnings": list(warnings_seen),
    }


def _print_info(info: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    def vec(v):
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"

    t = Table(show_header=False, box=None, pad_edge=False)
    t.add_column("key", style="bold")
    t.add_column("value")
    rows = [
        ("file", info["path"] or "-"),
        ("format", info["format"] or "-"),
        ("name", info["name"] or "-"),
        ("frames", str(info["frames"])),
        ("vertices", str(info["vertices"])),
        ("faces", str(info["faces"])),
        ("fps", f"{info['fps']:g}  ({info['duration_s']:.3g} s)"),
        ("bbox min", vec(info["bbox"]["min"])),
        ("bbox max", vec(info["bbox"]["max"])),
        ("bbox diagonal", f"{info['bbox']['diagonal']:.6g}"),
        ("components", str(info["components"])),
        ("boundary loops", f"{info['boundary_loops']}" + ("  (closed)" if info["closed"] else "")),
        ("non-manifold edges", str(info["non_manifold_edges"])),
        ("duplicate faces", str(info["duplicate_faces"])),
        ("degenerate faces", f"{info['degenerate_faces']} in frame 0, {info['degenerate_faces_any_frame']} in any frame"),
        ("isolated vertices", str(info["isolated_vertices"])),
        ("connectivity", info["connectivity"]),
    ]
    if info["groups"]:
        rows.append(("groups", ", ".join(f"{k} ({n})" for k, n in info["groups"].items())))
    for k, v in rows:
        t.add_row(k, v)
    Console(file=sys.stdout, highlight=False, soft_wrap=True).print(t)


def parse_param(text: str):
    """``key=value`` to ``(key, value)``; the value becomes a bool, int, float, list or stays a string.

    >>> parse_param("legs=4"), parse_param("speed=1.5"), parse_param("name=bob"), parse_param("loop=true")
    (('legs', 4), ('speed', 1.5), ('name', 'bob'), ('loop', True))
    """
    if "=" not in text:
        raise UsageError(f"--param: expected key=value, got {text!r}")
    key, raw = (s.strip() for s in text.split("=", 1))
    if not key.isidentifier():
        raise UsageError(f"--param: expected a parameter name before '=', got {key!r}")
    low = raw.lower()
    if low in ("true", "yes", "on"):
        return key, True
    if low in ("false", "no", "off"):
        return key, False
    for conv in (int, float):
        try:
            return key, conv(raw)
        except ValueError:
            pass
    if raw.startswith("[") or raw.startswith("{"):
        try:
            return key, json.loads(raw)
        except json.JSONDecodeError:
            raise UsageError(f"--param {key}: expected a JSON list/object, got {raw!r}") from None
    return key, raw


def _parse_at(text: Optional[str]):
    if text is None:
        return None
    try:
        return [int(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        raise UsageError(f"--at: expected frame numbers separated by commas (e.g. 0,10,20), got {text!r}") from None


def register(app: typer.Typer) -> None:
    """Add ``info``, ``convert`` and ``render`` to the typer app."""

    @app.command("info")
    def info_cmd(
        inp: Path = typer.Argument(..., metavar="IN", parser=seq_path,
                                  help="Sequence: a file, an OBJ folder, glob or %04d pattern; - for stdin."),
        faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh giving the faces of a .pc2/.mdd cache."),
        as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table (with groups' bounding boxes)."),
        output: Optional[Path] = typer.Option(None, "--output", "-o", help="Write the JSON to this file instead."),
        force: bool = ForceOption,
    ):
        """Frames, vertices, faces, fps, bounding box, components, boundary loops, degenerate faces."""
        faces_s = None if faces is None else str(faces)
        target = output_path(output, force, inputs=files_read(inp, faces_s) if inp != "-" else []) if output else None
        seen: list[str] = []
        seq = load_input(inp, faces_s, collect=seen, lazy=True)
        info = sequence_info(seq, inp, seen)
        if faces is not None:
            info["faces_from"] = str(faces)
        if as_json or target is not None:
            info["group_info"] = seq.group_summary()  # per group at frame 0: vertices, centroid, bbox, radius
            if target is not None:
                write_json(info, target)
                done(str(target))
            else:
                print(dumps_json(info))
        else:
            _print_info(info)
            if not state.quiet:
                for w in seen:
                    print(f"warning: {w}", file=sys.stderr)

    @app.command("convert")
    def convert_cmd(
        inp: Path = typer.Argument(..., metavar="IN", parser=seq_path, help="Input sequence (- for NPZ/PC2/MDD on stdin)."),
        out_pos: Optional[Path] = typer.Argument(None, metavar="[OUT]", parser=seq_path, help="Output (or -o OUT)."),
        output: Optional[Path] = typer.Option(None, "--output", "-o", metavar="OUT", parser=seq_path,
                                             help="Output; the format is chosen by the extension (or --format)."),
        faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh giving the faces of a .pc2/.mdd input."),
        fps: Optional[float] = typer.Option(None, "--fps", help="Frames per second of the output."),
        frames: Optional[str] = typer.Option(None, "--frames", metavar="A:B", help="Frames start:stop (stop excluded), start:stop[:step] or one frame k."),
        fmt: Optional[str] = FormatOption,
        up: Optional[str] = UpOption,
        force: bool = ForceOption,
    ):
        """Convert between formats (OBJ sequence, PC2, MDD, NPZ, USD, glTF, Alembic ...)."""
        t0 = time.perf_counter()
        if (out_pos is None) == (output is None):
            raise UsageError("convert: expected one output, -o OUT (or a second argument)"
                             + (f", got both {out_pos} and {output}" if out_pos is not None else ""))
        out = resolve_output(output if output is not None else out_pos, fmt)
        check_fps(fps)
        faces_s = None if faces is None else str(faces)
        target, reads = prepare_output(out, force, inp, faces_s)
        seq = load_input(inp, faces_s, fps=fps, up=up, lazy=True)
        seq = seq.frames(frames)
        with progress(f"writing {target.name}", total=None):
            save_output(seq, out, force, reads, fmt)
        done(out if out != "-" else f"- ({fmt})", seq, t0)

    @app.command("render")
    def render_cmd(
        inp: Path = typer.Argument(..., metavar="IN", parser=seq_path, help="Sequence to render."),
        output: Path = typer.Option(..., "--output", "-o", help="OUT.png (frame or filmstrip), OUT.gif or OUT.mp4."),
        compare: Optional[Path] = typer.Option(None, "--compare", metavar="OTHER", parser=seq_path,
                                               help="A second sequence shown side by side."),
        faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh giving the faces of .pc2/.mdd inputs."),
        frames: Optional[str] = typer.Option(None, "--frames", metavar="A:B", help="Frame range start:stop (stop excluded)."),
        frame: Optional[int] = typer.Option(None, "--frame", help="PNG of this one frame."),
        filmstrip: Optional[int] = typer.Option(None, "--filmstrip", help="PNG filmstrip of N evenly spaced frames."),
        at: Optional[str] = typer.Option(None, "--at", help="PNG filmstrip of these frames, e.g. 0,10,20."),
        size: str = typer.Option("640x480", "--size", help="Size of one panel, WIDTHxHEIGHT."),
        fps: Optional[float] = typer.Option(None, "--fps", help="Video frame rate (default: the sequence's)."),
        labels: Optional[str] = typer.Option(None, "--labels", help="Panel captions, comma separated."),
        force: bool = ForceOption,
    ):
        """Render offscreen to a PNG (one frame or a filmstrip), a GIF or an MP4."""
        t0 = time.perf_counter()
        faces = None if faces is None else str(faces)

        ext = Path(output).suffix.lower()
        if ext not in (".png", ".gif", ".mp4"):
            raise UsageError(f"{output}: expected an output ending in .png, .gif or .mp4, got {ext or 'no extension'!r}")
        if ext != ".png":
            for flag, val in (("--frame", frame), ("--filmstrip", filmstrip), ("--at", at)):
                if val is not None:
                    raise UsageError(f"{flag}: only for a .png output, got {output}")
        check_fps(fps)
        panel = render.parse_size(size)
        at_list = _parse_at(at)
        reads = files_read(inp, faces) + (files_read(compare, faces) if compare is not None else [])
        target = output_path(output, force, inputs=reads)
        if faces is not None and not (is_point_cache(inp) or (compare is not None and is_point_cache(compare))):
            raise UsageError(f"--faces: only for .pc2/.mdd point caches, but {inp} carries its own faces")
        seqs = [load_input(inp, faces, strict=False)]
        if compare is not None:
            other = load_input(compare, faces, strict=False)
            if other.n_frames != seqs[0].n_frames:
                raise UsageError(
                    f"--compare: {compare} has {other.n_frames} frames but {inp} has {seqs[0].n_frames} "
                    "(expected the same number)")
            seqs.append(other)
        if labels is not None:
            label_list = [s.strip() for s in labels.split(",")]
            if len(label_list) != len(seqs):
                raise UsageError(f"--labels: expected {len(seqs)} comma-separated label(s), got {labels!r}")
        elif compare is not None:
            label_list = [Path(inp).name, Path(compare).name]
        else:
            label_list = None
        n = seqs[0].n_frames
        if ext == ".png":
            if frame is None and at_list is None and filmstrip is None:
                count = render.output.FILMSTRIP_FRAMES
            else:
                count = filmstrip
            chosen = render.pick_frames(n, count=count, at=at_list, frames=frames, frame=frame)
        else:
            chosen = render.pick_frames(n, frames=frames)
        with progress(f"rendering {target.name}", total=len(chosen)) as advance:
            render.render_to_file(seqs, target, frames=chosen, size=panel, labels=label_list, fps=fps,
                                  progress=advance)
        done(f"{output}: {_frames(len(chosen))}", t0=t0)
