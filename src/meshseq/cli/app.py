"""Entry point of the ``meshseq`` command line.

Each group of commands lives in its own module with a ``register(app)``
function; this module only assembles them and turns user errors into one
``error: ...`` line with exit status 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import importlib
import signal
import sys
import warnings

import typer

from .. import __version__
from ..core.errors import MeshseqError
from .common import native_output_hidden, state

COMMAND_MODULES = ["cmd_io", "cmd_deform", "cmd_edit", "cmd_footprints", "cmd_pick", "cmd_studio", "cmd_correspond"]

app = typer.Typer(
    name="meshseq",
    help="Gradient-domain editing of deforming mesh sequences.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool):
    if value:
        print(f"meshseq {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks of errors."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars or warnings."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
):
    state.debug = debug
    state.quiet = quiet
    if quiet:
        warnings.simplefilter("ignore")


for _name in COMMAND_MODULES:
    importlib.import_module(f"{__package__}.{_name}").register(app)


def _format_warning(message, category, filename, lineno, line=None):
    return f"warning: {message}\n"


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    The command runs inside one output transaction (:func:`meshseq._fileutil.transaction`):
    its outputs appear together when it succeeds and none of them (no temporary either) when it
    fails or is stopped by SIGINT / SIGTERM / SIGHUP (exit status ``128 + signal``).
    """
    from ..core._fileutil import install_interrupt_handlers

    warnings.formatwarning = _format_warning
    args = sys.argv[1:] if argv is None else [str(a) for a in argv]
    restore = install_interrupt_handlers()
    try:
        with native_output_hidden(enabled="--debug" not in args):
            return _run(args)
    finally:
        restore()


class _Failed(Exception):
    """The command ended with a non-zero status: roll its outputs back."""

    def __init__(self, code: int):
        self.code = code


def _interrupted(signum=None) -> int:
    from ..core._fileutil import received_signal

    signum = received_signal() or signum or signal.SIGINT
    name = signal.Signals(signum).name
    print(f"error: {'interrupted' if signum == signal.SIGINT else 'stopped'} by {name}", file=sys.stderr)
    return 128 + int(signum)


GLOBAL_FLAGS = ("-q", "--quiet", "--debug")


def _hoist_global_flags(argv: list[str]) -> list[str]:
    """``meshseq edit IN SPEC -o OUT -q`` means ``meshseq -q edit ...``: the global flags may follow the command."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    flags = [a for a in argv[:end] if a in GLOBAL_FLAGS]
    rest = [a for a in argv[:end] if a not in GLOBAL_FLAGS]
    return flags + rest + argv[end:]


def _run(argv) -> int:
    from ..core._fileutil import received_signal, transaction

    argv = _hoist_global_flags(argv)

    try:
        with transaction():
            rv = app(args=argv, prog_name="meshseq", standalone_mode=False)
            code = rv if isinstance(rv, int) else 0
            if code == 130 and received_signal() is not None:
                raise KeyboardInterrupt  # typer turned the interrupt into Exit(130)
            if code != 0:
                raise _Failed(code)
    except _Failed as e:
        return e.code
    except typer.Exit as e:
        return e.exit_code
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else 2
    except MeshseqError as e:
        if state.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a missing file, no permission, a full disk ...: the user's environment
        if state.debug or e.strerror is None:
            raise
        where = f"{e.filename}: " if e.filename is not None else ""
        print(f"error: {where}{e.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        return _interrupted(getattr(e, "signum", None))
    except MemoryError as e:  # an input or a request too large for this machine: say so, no traceback
        if state.debug:
            raise
        print(f"error: out of memory ({str(e)[:120] or 'MemoryError'}); expected a smaller input or request",
              file=sys.stderr)
        return 2
    except Exception as e:  # click (vendored by typer) usage errors arrive here in standalone_mode=False
        kind = type(e).__name__
        if kind in ("UsageError", "BadParameter", "MissingParameter", "NoSuchOption", "BadOptionUsage",
                    "BadArgumentUsage", "NoArgsIsHelpError", "FileError") and hasattr(e, "format_message"):
            if kind == "NoArgsIsHelpError":
                print(e.format_message(), file=sys.stderr)
                return 2
            print(f"error: {e.format_message()}", file=sys.stderr)
            return 2
        if kind == "Abort":
            return 1
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
