"""Shared command-line plumbing: error reporting, output checks, progress bars."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Optional

import typer

from .._fileutil import FORCE_HINT, check_output
from ..errors import MeshseqError, UsageError

__all__ = [
    "state",
    "fail",
    "output_path",
    "prepare_output",
    "save_output",
    "load_input",
    "is_point_cache",
    "progress",
    "console_err",
    "ForceOption",
    "UpOption",
    "POINT_CACHE_EXTS",
    "native_stderr_hidden",
]

#: point caches take their faces from elsewhere (the OBJ beside them or --faces)
POINT_CACHE_EXTS = (".pc2", ".mdd")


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


def is_point_cache(path) -> bool:
    return Path(str(path)).suffix.lower() in POINT_CACHE_EXTS


def load_input(path: str, faces: Optional[str] = None, fps: Optional[float] = None,
               collect: Optional[list] = None, strict: bool = True, up: Optional[str] = None):
    """Read a sequence for a command; ``--faces`` only goes to point caches (``strict``: refuse it for others).

    MeshWarnings go to ``collect`` if given, else to the usual ``warning:`` lines; ``up`` (``--up``)
    replaces the up axis the file gives.
    """
    seq = _load_input(path, faces, fps, collect, strict)
    return seq if up is None else seq.replace(up=up)


def _load_input(path, faces, fps, collect, strict):
    from .. import load
    from ..sequence import MeshWarning

    face_arg = faces if is_point_cache(path) else None
    if strict and faces is not None and face_arg is None:
        raise UsageError(f"--faces: only for .pc2/.mdd point caches, but {path} carries its own faces")
    with progress(f"reading {Path(path).name}", total=None):
        if collect is None:
            return load(path, faces=face_arg, fps=fps)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", MeshWarning)
            seq = load(path, faces=face_arg, fps=fps)
        for w in caught:
            if issubclass(w.category, MeshWarning):
                collect.append(str(w.message))
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return seq


def prepare_output(output, force: bool, inp: str, faces: Optional[str] = None, extra_inputs=()) -> tuple[Path, list]:
    """Check a sequence output before any work; returns ``(path, inputs)`` for :func:`save_output`.

    ``inputs`` are every file the read of ``inp`` touches (:func:`meshseq.io.files_read`) plus
    ``extra_inputs`` (a spec file ...), so the writer never replaces or deletes one of them.
    """
    from ..io import check_sequence_output, files_read

    reads = list(files_read(inp, faces)) + [Path(p) for p in extra_inputs if p is not None]
    target = output_path(output, force, inputs=reads)
    check_sequence_output(output, reads)  # also: an unknown extension fails before any reading
    return target, reads


def save_output(seq, path, force: bool, inputs=()) -> list[Path]:
    """:func:`meshseq.save` for a command: ``--force`` wording, and never over what is read.

    ``inputs`` should come from :func:`meshseq.io.files_read`, so that the writer also refuses
    files it would write beside the target (the OBJ of a point cache) or delete (stale frames of
    a pattern) when they are read, and asks for ``--force`` before replacing any of them.
    """
    from .. import save

    return save(seq, path, overwrite=force, inputs=inputs, overwrite_hint=FORCE_HINT)


@contextlib.contextmanager
def progress(description: str, total: int | None = None):
    """A rich progress bar on stderr; yields ``advance(n=1)``.  Silent when stderr is not a terminal.

    With ``MESHSEQ_PROGRESS=lines`` in the environment it writes ``progress: <description> <done>/<total>``
    lines instead (``?`` for an unknown total), for a caller that reads a pipe (the Blender add-on).
    """
    import os

    if os.environ.get("MESHSEQ_PROGRESS") == "lines" and not state.quiet:
        yield from _line_progress(description, total)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    disable = state.quiet or not sys.stderr.isatty()
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console_err(),
        transient=True,
        disable=disable,
    ) as p:
        task = p.add_task(description, total=total)

        def advance(n: int = 1, total: int | None = None):
            if total is not None:
                p.update(task, total=total)
            p.advance(task, n)

        yield advance


def _line_progress(description: str, total: int | None):
    done = [0, total]

    def advance(n: int = 1, total: int | None = None):
        if total is not None:
            done[1] = total
        done[0] += n
        print(f"progress: {description} {done[0]}/{done[1] if done[1] is not None else '?'}", file=sys.stderr, flush=True)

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
def native_stderr_hidden(enabled: bool = True):
    """Send what native code writes on file descriptor 2 (CHOLMOD, Alembic's C++) to a scratch file.

    Python's ``sys.stderr`` (our ``error:`` and ``warning:`` lines, progress bars) keeps writing to
    the terminal through a copy of the descriptor.  Not with ``--debug`` (the raw output may help),
    and not when ``sys.stderr`` is not the process's own (under pytest's capture).
    """
    try:
        own = sys.stderr is sys.__stderr__ and sys.stderr.fileno() == 2
    except (AttributeError, OSError, ValueError):
        own = False
    if not (own and enabled):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    original = sys.stderr
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        err = os.fdopen(os.dup(saved), "w", buffering=1, encoding=original.encoding, errors="backslashreplace")
        sys.stderr = err
        try:
            yield
        finally:
            with contextlib.suppress(OSError, ValueError):
                err.flush()
            sys.stderr = original
            os.dup2(saved, 2)
            os.close(saved)
            with contextlib.suppress(OSError, ValueError):
                err.close()
