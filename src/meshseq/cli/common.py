"""Shared command-line plumbing: error reporting, output checks, progress bars."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import typer

from .._fileutil import FORCE_HINT, check_output
from ..errors import MeshseqError, UsageError

__all__ = ["state", "fail", "output_path", "save_output", "progress", "console_err", "ForceOption"]


class _State:
    debug: bool = False
    quiet: bool = False


state = _State()

ForceOption = typer.Option(False, "--force", help="Replace an existing output.")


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
    """A rich progress bar on stderr; yields ``advance(n=1)``.  Silent when stderr is not a terminal."""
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
