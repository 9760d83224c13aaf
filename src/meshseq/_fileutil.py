"""Atomic writes: outputs go to a temporary file beside the target and are renamed into place."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from .errors import UsageError

__all__ = ["atomic_path", "atomic_dir", "check_output", "FORCE_HINT"]


#: how to allow replacing an existing output, on the command line
FORCE_HINT = "use --force"


def check_output(path, force: bool = False, inputs=(), hint: str = FORCE_HINT) -> Path:
    """Refuse to write over an input, or over an existing output without ``force``.

    The one output check: the commands call it (through ``cli.common.output_path``) before
    any work, every writer in :mod:`meshseq.io` calls it for each file it writes.

    Parameters
    ----------
    path : str or Path
        A file (or folder) about to be written.
    force : bool
        Replace ``path`` if it exists (an input is refused all the same).
    inputs : iterable of str or Path or None
        Paths that are read and must not be written over (``None`` entries are skipped).
    hint : str
        How the caller allows replacing, for the message: ``"use --force"`` on the command line,
        ``"pass overwrite=True"`` from the library.

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        ``path`` is one of ``inputs``, or exists and ``force`` is false.
    """
    path = Path(path)
    for src in inputs or ():
        if src is None:
            continue
        try:
            same = Path(src).resolve() == path.resolve()
        except OSError:
            same = False
        if same:
            what = "folder" if path.is_dir() else "file"
            raise UsageError(f"{path}: refusing to write over the input {what}")
    if path.exists() and not force:
        raise UsageError(f"{path}: output exists ({hint} to replace it)")
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path in the target's folder; on success rename it onto ``path``.

    The temporary keeps the target's extension (or ``suffix``) so libraries that
    choose a format by extension still work.  On error the temporary is removed
    and the target is left untouched.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    ext = suffix if suffix is not None else "".join(path.suffixes[-1:])
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{ext}", dir=parent)
    os.close(fd)
    tmp = Path(tmp)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; an output gets the usual permissions
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_dir(path):
    """Yield a temporary folder beside ``path``; on success it replaces ``path``."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=parent))
            os.replace(path, old / path.name)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
