"""One exception family for user-facing errors.

Every error a user can cause (a bad file, a bad spec, an impossible constraint)
is a :class:`MeshseqError`.  Its message is one line that says where (file,
line, spec key), what was expected and what came.  The command line prints it
as ``error: <message>`` and exits with status 2.
"""

from __future__ import annotations

__all__ = [
    "MeshseqError",
    "FormatError",
    "SpecError",
    "ConstraintError",
    "UsageError",
    "Interrupted",
]


class MeshseqError(Exception):
    """Base class of all user-facing meshseq errors."""


class FormatError(MeshseqError, ValueError):
    """A file could not be read or written: wrong magic, truncated, inconsistent counts.

    Parameters
    ----------
    path : str or path-like
        The file concerned.
    message : str
        What was expected and what came.
    line : int, optional
        1-based line number in a text file.
    """

    def __init__(self, path, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")


class SpecError(MeshseqError, ValueError):
    """An edit spec is invalid.  ``key`` is the dotted key path (``keyframes[2].handles.nose``).

    ``source`` is the spec's file; :meth:`with_source` adds it to an error raised where only the
    parsed spec was known (a frame out of range for the sequence, an unknown group).
    """

    def with_source(self, source) -> "SpecError":
        """This error naming ``source`` (itself when it already names a file)."""
        if self.source or source is None:
            return self
        return SpecError(self.message, key=self.key, source=str(source))

    def __init__(self, message: str, key: str | None = None, source: str | None = None):
        self.key = key
        self.source = source
        self.message = message
        prefix = ""
        if source:
            prefix += f"{source}: "
        if key:
            prefix += f"{key}: "
        super().__init__(prefix + message)


class ConstraintError(MeshseqError, ValueError):
    """Constraints cannot be met or leave the problem under-determined."""


class UsageError(MeshseqError, ValueError):
    """A bad argument to a public function or command."""


class Interrupted(KeyboardInterrupt):
    """A signal (SIGINT, SIGTERM, SIGHUP) stopped the command; ``signum`` says which.

    A ``KeyboardInterrupt``, so that code which stops cleanly on Ctrl-C stops cleanly on
    SIGTERM too; the command line exits with ``128 + signum`` (130, 143, 129).
    """

    def __init__(self, signum: int):
        import signal

        self.signum = int(signum)
        try:
            self.name = signal.Signals(self.signum).name
        except ValueError:
            self.name = f"signal {self.signum}"
        super().__init__(self.name)


# The classes live here (the bottom layer) but are published as ``meshseq.errors``: that is the path
# users catch them by, and the one a traceback or a doctest shows.
for _cls in (MeshseqError, FormatError, SpecError, ConstraintError, UsageError, Interrupted):
    _cls.__module__ = "meshseq.errors"
del _cls
