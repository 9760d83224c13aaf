"""The ``meshseq`` command line.  It holds no algorithm: every command calls the library."""

from __future__ import annotations

import sys

from .. import __version__


def main(argv=None) -> int:
    """Console entry point: ``meshseq --version`` answers without importing typer, numpy or the
    commands (cold start well under 0.5 s); everything else runs :func:`meshseq.cli.app.main`."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args == ["--version"]:
        print(f"meshseq {__version__}")
        return 0
    try:
        import rich  # noqa: F401  (the command line's extras, asked for here so that a core install
        import typer  # noqa: F401  gets the pip hint instead of a ModuleNotFoundError)
    except ImportError as e:
        print(f"error: the command line needs {e.name or 'typer'}: pip install 'meshseq[cli]'", file=sys.stderr)
        return 2
    from .app import main as app_main  # the one lazy import of the command line: typer only past --version

    return app_main(argv)
