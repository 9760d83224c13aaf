"""Shared command-line plumbing: error reporting, output checks, progress bars."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

import typer

from .. import io
from ..core._fileutil import FORCE_HINT, check_output, transaction
from ..core.errors import MeshseqError, SpecError, UsageError
from ..io import check_sequence_output, files_read, format_for
from ..io._input import PIPE_FORMATS, POINT_CACHE_EXTS
from ..io.obj import is_printf

__all__ = [
    "state",
    "fail",
    "output_path",
    "prepare_output",
    "report_output",
    "save_output",
    "load_input",
    "is_point_cache",
    "progress",
    "console_err",
    "ForceOption",
    "UpOption",
    "POINT_CACHE_EXTS",
    "native_output_hidden",
    "seq_path",
]

#: point caches take their faces from elsewhere (the OBJ beside them or --faces)


class _State:
    debug: bool = False
    quiet: bool = False


state = _State()

ForceOption = typer.Option(False, "--force", help="Replace an existing output.")
UpOption = typer.Option(None, "--up", help="Up axis of the input (+Y, +Z, ...; default: what the file says, else +Y).")


def console_err():
    from rich.console import Console

    return Console(stderr=True)


def fail(message: str) -> "typer.Exit":
    """Print ``error: <message>`` on stderr and return the exit (raise it)."""
    print(f"error: {message}", file=sys.stderr)
    return typer.Exit(2)


def output_path(path, force: bool, inputs=()) -> Path:
    """Check an output path (exists without --force, or equal to an input) before any work.

    Also refuses an output below something that is a file (``notes.txt/out.npz``).
    """
    p = Path(path)
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{p}: cannot create it, {parent} is a file, not a folder")
            break
    return check_output(path, force=force, inputs=inputs, hint=FORCE_HINT)


def seq_path(text: str) -> str:
    """A sequence path as typed (``parser=`` of a ``Path`` option): a trailing ``/`` names a folder, which pathlib drops."""
    return text


def is_point_cache(path) -> bool:
    return Path(str(path)).suffix.lower() in POINT_CACHE_EXTS


#: formats that can go through a pipe (``-`` for stdin / stdout): one self-contained file
STREAM_FORMATS = PIPE_FORMATS
#: ``--format`` values: a file format by its name, or ``folder`` for a folder of OBJ frames
FORMAT_CHOICES = ("npz", "pc2", "mdd", "obj", "off", "ply", "usd", "usda", "usdc", "gltf", "glb", "abc", "folder")

FormatOption = typer.Option(None, "--format", metavar="FORMAT",
                            help="Output format when OUT does not say: npz, pc2 or mdd for '-' (stdout); "
                                 "folder for a folder of OBJ frames; else it must agree with OUT's extension.")


def load_input(path: str, faces: Optional[str] = None, fps: Optional[float] = None,
               collect: Optional[list] = None, strict: bool = True, up: Optional[str] = None, lazy: bool = False):
    """Read a sequence for a command: :func:`meshseq.io.load_input` (``-`` = stdin, ``--faces`` only for
    point caches when ``strict``, ``--up``, MeshWarnings into ``collect``; a ``.zarr`` read whole unless
    ``lazy``) with a "reading ..." progress line."""
    shown = progress(f"reading {Path(str(path)).name}", total=None) if str(path) != "-" else contextlib.nullcontext()
    with shown:
        return io.load_input(path, faces=faces, fps=fps, up=up, collect=collect, strict=strict, lazy=lazy)


def resolve_output(output, fmt: Optional[str] = None) -> str:
    """The output path a command writes, after ``--format``; refuses a path that does not say its format.

    ``-`` (stdout) needs ``--format npz|pc2|mdd``; ``--format folder`` makes OUT a folder of OBJ
    frames; a path with no known extension that is not a folder (``out/``, an existing folder) or
    a ``%04d`` pattern is refused instead of silently becoming a folder.
    """
    s = str(output)
    if fmt is not None and fmt not in FORMAT_CHOICES:
        raise UsageError(f"--format: expected one of {', '.join(FORMAT_CHOICES)}, got {fmt!r}")
    if s == "-":
        if fmt not in STREAM_FORMATS:
            raise UsageError(f"-: writing to stdout needs --format {'|'.join(STREAM_FORMATS)}"
                             + (f" (a {fmt} output needs a file name)" if fmt else ""))
        if sys.stdout.isatty():
            raise UsageError(f"-: refusing to write binary {fmt} to a terminal; redirect stdout (> out.{fmt})")
        return s
    if fmt == "folder":
        if Path(s).suffix and not Path(s).is_dir():
            raise UsageError(f"--format folder: expected a folder name, got {s} (it ends in {Path(s).suffix})")
        return s.rstrip("/") + "/"
    if any(c in Path(s).name for c in "*?") and not Path(s).exists():
        folder = Path(s).parent
        raise UsageError(f"{s}: a glob names files to read, not an output; expected a folder ({folder}/) "
                         f"or a pattern such as {folder / 'frame_%04d.obj'}")
    folder_like = s.endswith(("/", os.sep)) or Path(s).is_dir() or is_printf(s)
    if not folder_like and not Path(s).suffix:
        name = Path(s).name
        raise UsageError(f"{s}: no extension to choose a format by; expected e.g. {name}.npz, "
                         f"or {name}/ (or --format folder) for a folder of OBJ frames")
    got = format_for(s, writing=True)  # an unknown extension fails here
    if fmt is not None:
        ext = Path(s).suffix.lower().lstrip(".")
        same = got.name == "obj-sequence" if fmt == "folder" else (ext == fmt or got.name == fmt)
        if not same:
            raise UsageError(f"--format {fmt}: expected an output that is {fmt}, got {s} ({got.name})")
    return s


def prepare_output(output, force: bool, inp: str, faces: Optional[str] = None, extra_inputs=()) -> tuple[Path, list]:
    """Check a sequence output before any work; returns ``(path, inputs)`` for :func:`save_output`.

    ``inputs`` are every file the read of ``inp`` touches (:func:`meshseq.io.files_read`) plus
    ``extra_inputs`` (a spec file ...), so the writer never replaces or deletes one of them.
    """
    reads = (list(files_read(str(inp), faces)) if str(inp) != "-" else []) + \
        [Path(p) for p in extra_inputs if p is not None]
    if str(output) == "-":
        return Path("-"), reads
    target = output_path(output, force, inputs=reads)
    check_sequence_output(str(output), reads)  # also: an unknown extension fails before any reading
    return target, reads


def report_output(report, output, force: bool, inputs=()) -> Optional[Path]:
    """``--report``'s path (None without one), checked like an output and refused when it is the ``-o`` file."""
    if report is None:
        return None
    if str(output) != "-" and Path(report).resolve() == Path(output).resolve():
        raise UsageError(f"--report: expected a file other than the output, got {report} (the same as -o)")
    return output_path(report, force, inputs=inputs)


def save_output(seq, path, force: bool, inputs=(), fmt: Optional[str] = None) -> list[Path]:
    """:func:`meshseq.save` for a command: ``--force`` wording, and never over what is read.

    ``inputs`` should come from :func:`meshseq.io.files_read`, so that the writer also refuses
    files it would write beside the target (the OBJ of a point cache) or delete (stale frames of
    a pattern) when they are read, and asks for ``--force`` before replacing any of them.
    ``-`` writes ``fmt`` (npz, pc2, mdd) to stdout.
    """
    if str(path) == "-":
        extra = {"npz": {}, "pc2": {"write_obj": False, "sidecar": False}, "mdd": {"write_obj": False}}[fmt]
        with tempfile.TemporaryDirectory(prefix="meshseq-stdout-") as d:
            tmp = Path(d) / f"stdout.{fmt}"
            with transaction(own=True):
                io.save(seq, tmp, **extra)
            out = sys.stdout.buffer
            with open(tmp, "rb") as f:
                shutil.copyfileobj(f, out, 1 << 20)
            out.flush()
        return []
    return io.save(seq, str(path), overwrite=force, inputs=inputs, overwrite_hint=FORCE_HINT)


#: the largest frame rate an option accepts
MAX_FPS = 10_000.0


def check_fps(fps: Optional[float]) -> Optional[float]:
    """``--fps``: a finite positive number up to :data:`MAX_FPS` (or None)."""
    if fps is not None and not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise UsageError(f"--fps: expected a positive number up to {MAX_FPS:g}, got {fps:g}")
    return fps


def done(what: str, seq=None, t0: Optional[float] = None, extra: str = "") -> None:
    """The one-line success summary on stderr (silenced by ``--quiet``): what was written, frames, time."""
    if state.quiet:
        return
    parts = [what]
    if seq is not None:
        parts.append(f"{seq.n_frames} frame{'s' if seq.n_frames != 1 else ''}, {seq.n_vertices} vertices, "
                     f"{seq.n_faces} faces")
    line = f"wrote {parts[0]}" + (f": {parts[1]}" if len(parts) > 1 else "") + extra
    if t0 is not None:
        line += f" in {time.perf_counter() - t0:.1f} s"
    print(line, file=sys.stderr)


@contextlib.contextmanager
def spec_file(path):
    """Name the spec file in a SpecError raised where only the parsed spec was known (a frame out of range)."""
    try:
        yield
    except SpecError as e:
        raise e.with_source(path) from None


@contextlib.contextmanager
def progress(description: str, total: int | None = None):
    """A rich progress bar on stderr; yields ``advance(n=1)``.  Silent when stderr is not a terminal.

    With ``MESHSEQ_PROGRESS=lines`` in the environment it writes ``progress: <description> <done>/<total>``
    lines instead (``?`` for an unknown total), for a caller that reads a pipe (the Blender add-on).
    """
    if os.environ.get("MESHSEQ_PROGRESS") == "lines" and not state.quiet:
        yield from _line_progress(description, total)
        return
    if state.quiet or not sys.stderr.isatty():
        # nothing to show: no bar, and no rich.progress import (~45 ms CPU at start-up of every command)
        yield _no_progress
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console_err(),
        transient=True,
    ) as p:
        task = p.add_task(description, total=total)

        def advance(n: int = 1, total: int | None = None, stage: str | None = None, part=None):
            if total is not None:
                p.update(task, total=total)
            if stage is not None:
                p.update(task, description=_staged(description, stage, part))
            p.advance(task, n)

        yield advance


def _no_progress(n: int = 1, total: int | None = None, stage: str | None = None, part=None) -> None:
    """The ``advance`` of a progress bar that is not shown."""


def _staged(description: str, stage: str | None, part=None) -> str:
    """``editing``, ``editing: refinement 40/120``: the library's stage (``meshseq.spacetime``'s
    progress protocol) and its own count after the bar's description."""
    if stage is None or stage == "frames":
        return description
    if part is not None and part[1]:
        return f"{description}: {stage} {part[0]}/{part[1]}"
    return f"{description}: {stage}"


def _line_progress(description: str, total: int | None):
    done = [0, total]

    def advance(n: int = 1, total: int | None = None, stage: str | None = None, part=None):
        if total is not None:
            done[1] = total
        done[0] += n
        print(f"progress: {_staged(description, stage, part)} {done[0]}/{done[1] if done[1] is not None else '?'}",
              file=sys.stderr, flush=True)

    print(f"progress: {description} 0/{total if total is not None else '?'}", file=sys.stderr, flush=True)
    yield advance


def handle_errors(func, *args, **kwargs):
    """Run a command; turn user errors into one ``error:`` line and exit status 2."""
    try:
        return func(*args, **kwargs)
    except MeshseqError as e:
        if state.debug:
            raise
        raise fail(str(e)) from None
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        if state.debug:
            raise
        raise fail(f"{e.filename}: {e.strerror}") from None


@contextlib.contextmanager
def native_output_hidden(enabled: bool = True):
    """Send what native code prints on file descriptors 1 and 2 (CHOLMOD's ``printf`` warnings,
    Alembic's C++ ``ERROR:`` lines) to a scratch file, not the terminal.

    Python's ``sys.stdout`` / ``sys.stderr`` (results, ``error:`` and ``warning:`` lines, progress
    bars, ``-`` outputs) keep writing where they did, through copies of the descriptors.  Not with
    ``--debug`` (the raw output may help), and not for a stream that is not the process's own
    (under pytest's capture).
    """
    streams = []
    for name, fd in (("stdout", 1), ("stderr", 2)):
        stream = getattr(sys, name)
        try:
            own = stream is getattr(sys, f"__{name}__") and stream.fileno() == fd
        except (AttributeError, OSError, ValueError):
            own = False
        if own and enabled:
            streams.append((name, fd, stream))
    if not streams:
        yield
        return
    saved = []
    with tempfile.TemporaryFile() as sink:
        try:
            for name, fd, stream in streams:
                stream.flush()
                keep = os.dup(fd)
                os.dup2(sink.fileno(), fd)
                copy = os.fdopen(os.dup(keep), "w", buffering=1 if stream.line_buffering else -1,
                                 encoding=stream.encoding, errors=stream.errors)
                setattr(sys, name, copy)
                saved.append((name, fd, stream, keep, copy))
            yield
        finally:
            for name, fd, stream, keep, copy in reversed(saved):
                with contextlib.suppress(OSError, ValueError):
                    copy.flush()
                setattr(sys, name, stream)
                os.dup2(keep, fd)
                os.close(keep)
                with contextlib.suppress(OSError, ValueError):
                    copy.close()
