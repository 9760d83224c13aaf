"""Atomic writes: outputs go to a temporary file beside the target and are renamed into place.

A command writes all its outputs inside one :func:`transaction`: every temporary is staged and
the renames happen together at the end, so a command that fails half-way (an error, a full
disk, Ctrl-C or SIGTERM) leaves nothing it created behind — not the first of two outputs, not
a folder it made, not a temporary.  Outside a transaction each write commits on its own.

Interrupts: :func:`install_interrupt_handlers` turns SIGINT, SIGTERM and SIGHUP into
:class:`~meshseq.errors.Interrupted` (a ``KeyboardInterrupt``), so every ``with`` unwinds
and cleans up.  The short sections that must not be cut (creating a temporary and recording
it, the renames of a commit) run under :func:`deferred_interrupts`: a signal that arrives there
is raised when the section ends.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

from .errors import Interrupted, UsageError

__all__ = [
    "atomic_path",
    "atomic_dir",
    "check_output",
    "make_dirs",
    "remove_on_commit",
    "transaction",
    "deferred_interrupts",
    "install_interrupt_handlers",
    "json_ready",
    "dumps_json",
    "write_json",
    "FORCE_HINT",
]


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


# -- interrupts ---------------------------------------------------------------

class _Guard(threading.local):
    depth = 0
    pending: int | None = None
    received: int | None = None


_guard = _Guard()


@contextlib.contextmanager
def deferred_interrupts():
    """A section a signal handler installed by :func:`install_interrupt_handlers` does not cut.

    A signal that arrives inside is raised as :class:`Interrupted` when the outermost section ends.
    """
    _guard.depth += 1
    try:
        yield
    finally:
        _guard.depth -= 1
        if _guard.depth == 0 and _guard.pending is not None:
            signum, _guard.pending = _guard.pending, None
            raise Interrupted(signum)


def _on_signal(signum, frame):
    if _guard.received is not None:
        return  # already unwinding: let the clean-up finish
    _guard.received = signum
    if _guard.depth:
        _guard.pending = signum
        return
    raise Interrupted(signum)


def install_interrupt_handlers(signals=("SIGINT", "SIGTERM", "SIGHUP")):
    """Make SIGINT / SIGTERM / SIGHUP raise :class:`Interrupted`; returns ``restore()``.

    A no-op (``restore`` does nothing) outside the main thread, where Python cannot set handlers.
    ``received()`` tells which signal came (or ``None``).
    """
    old = {}
    _guard.received = None
    _guard.pending = None
    if threading.current_thread() is threading.main_thread():
        for name in signals:
            num = getattr(signal, name, None)
            if num is not None and signal.getsignal(num) is not signal.SIG_IGN:  # nohup, `cmd &` in a script
                old[num] = signal.signal(num, _on_signal)

    def restore():
        for num, handler in old.items():
            signal.signal(num, handler)

    return restore


def received_signal() -> int | None:
    """The signal number that interrupted the current command (``None`` when none came)."""
    return _guard.received


# -- transactions -------------------------------------------------------------

class _Transaction:
    """Staged outputs: ``(kind, tmp, target)`` with kind ``file``, ``dir`` or ``delete``."""

    def __init__(self):
        self.staged: list[tuple[str, Path | None, Path]] = []
        self.made_dirs: list[Path] = []

    def commit(self) -> None:
        with deferred_interrupts():
            for kind, _, target in self.staged:  # the renames that would fail, before any is done
                if kind == "file" and target.is_dir():
                    raise UsageError(f"{target}: expected a file name, got an existing folder")
                if kind == "dir" and target.exists() and not target.is_dir():
                    raise UsageError(f"{target}: expected a folder, got an existing file")
            while self.staged:
                kind, tmp, target = self.staged[0]
                if kind == "file":
                    os.replace(tmp, target)
                elif kind == "dir":
                    _replace_dir(tmp, target)
                else:
                    with contextlib.suppress(FileNotFoundError):
                        target.unlink()
                self.staged.pop(0)
            self.made_dirs.clear()

    def discard(self, item) -> None:
        kind, tmp, _ = item
        if item in self.staged:
            self.staged.remove(item)
        if tmp is not None:
            if kind == "dir":
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    tmp.unlink()

    def rollback(self) -> None:
        with deferred_interrupts():
            for item in list(self.staged):
                self.discard(item)
            for d in sorted(self.made_dirs, key=lambda p: len(p.parts), reverse=True):
                with contextlib.suppress(OSError):
                    d.rmdir()  # only when empty: never something the user put there
            self.made_dirs.clear()


class _Stack(threading.local):
    def __init__(self):
        self.items: list[_Transaction] = []


_stack = _Stack()  # per thread: the studio saves from worker threads


@contextlib.contextmanager
def transaction(own: bool = False):
    """Stage every atomic write inside; commit them together on success, remove them all on failure.

    Nested transactions join the outermost one (``own=True``: a separate one, committed at its end).  A failure (any exception, ``KeyboardInterrupt``
    included) removes the temporaries and the folders the writes created.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> try:
    ...     with transaction():
    ...         with atomic_path(d / "a.txt") as tmp:
    ...             _ = tmp.write_text("a")
    ...         raise RuntimeError("the second output failed")
    ... except RuntimeError:
    ...     pass
    >>> sorted(p.name for p in d.iterdir())
    []
    """
    current = _stack.items
    if current and not own:
        yield current[-1]
        return
    tx = _Transaction()
    current.append(tx)
    try:
        yield tx
        tx.commit()
    except BaseException:
        tx.rollback()
        raise
    finally:
        current.remove(tx)


@contextlib.contextmanager
def _staged():
    """The active transaction, or one of its own for a single write."""
    current = _stack.items
    if current:
        yield current[-1]
        return
    with transaction() as tx:
        yield tx


def make_dirs(path) -> Path:
    """``mkdir -p`` that records the folders it creates, so a failed transaction removes them."""
    path = Path(path)
    missing = []
    p = path
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    if _stack.items:
        _stack.items[-1].made_dirs.extend(missing)
    return path


def remove_on_commit(path) -> None:
    """Delete ``path`` when the transaction commits (at once outside a transaction)."""
    with _staged() as tx:
        tx.staged.append(("delete", None, Path(path)))


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


@contextlib.contextmanager
def _staged_temporary(kind: str, path: Path, create, mode: int):
    """Create a temporary with ``create(parent)`` beside ``path``, stage it, yield it; discard it on error."""
    with _staged() as tx:
        with deferred_interrupts():  # created and recorded, or neither
            tmp = Path(create(make_dirs(_parent(path))))
            item = (kind, tmp, path)
            tx.staged.append(item)
        os.chmod(tmp, mode & ~_umask())  # mkstemp / mkdtemp make 0600 / 0700; an output gets the usual permissions
        try:
            yield tmp
        except BaseException:
            with deferred_interrupts():
                tx.discard(item)
            raise


def _mkstemp(prefix: str, suffix: str):
    def create(parent):
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=parent)
        os.close(fd)
        return tmp

    return create


def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path in the target's folder; on success rename it onto ``path``.

    The temporary keeps the target's extension (or ``suffix``) so libraries that
    choose a format by extension still work.  On error the temporary is removed
    and the target is left untouched.  Inside a :func:`transaction` the rename
    waits for the transaction's commit.
    """
    path = Path(path)
    ext = suffix if suffix is not None else "".join(path.suffixes[-1:])
    return _staged_temporary("file", path, _mkstemp(f".{path.stem}.", f".tmp{ext}"), 0o666)


def atomic_dir(path):
    """Yield a temporary folder beside ``path``; on success it replaces ``path``."""
    path = Path(path)
    return _staged_temporary("dir", path, lambda parent: tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp",
                                                                           dir=parent), 0o777)


def _replace_dir(tmp: Path, path: Path) -> None:
    parent = _parent(path)
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=parent))
        os.replace(path, old / path.name)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


# -- strict JSON ----------------------------------------------------------------

def json_ready(obj):
    """``obj`` with numpy scalars and arrays as plain numbers and lists, NaN and ±inf as ``None``.

    Examples
    --------
    >>> import numpy as np
    >>> json_ready({"a": np.float32(1.5), "b": [float("nan"), np.inf], "c": np.arange(2)})
    {'a': 1.5, 'b': [None, None], 'c': [0, 1]}
    """
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def dumps_json(obj, indent: int | None = 2) -> str:
    """Strict JSON text (no ``NaN`` / ``Infinity`` tokens, which strict parsers reject) of :func:`json_ready` ``(obj)``."""
    import json

    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)


def write_json(obj, path, indent: int | None = 2) -> None:
    """Write :func:`dumps_json` ``(obj)`` and a newline to ``path``, atomically."""
    text = dumps_json(obj, indent) + "\n"
    with atomic_path(Path(path)) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
