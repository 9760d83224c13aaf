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
from ..core import numba_cache
from ..core._fileutil import install_interrupt_handlers, received_signal, transaction
from ..core.errors import MeshseqError
from .common import native_output_hidden, state

#: Every command: the module that defines it (``register(app)``) and its one-line help, in the order
#: ``meshseq --help`` lists them.  This table is the one place the command line imports its own modules
#: lazily (docs/architecture.md): a run imports the module of its command only, so a command module may
#: import what it needs at its top; ``meshseq --help`` lists the commands from here without importing any.
#: tests/cli/test_cli_command_table.py checks the help lines against the modules.
COMMANDS: dict[str, tuple[str, str]] = {
    "info": ("cmd_io", "Frames, vertices, faces, fps, bounding box, components, boundary loops, degenerate faces."),
    "convert": ("cmd_io", "Convert between formats (OBJ sequence, PC2, MDD, NPZ, USD, glTF, Alembic ...)."),
    "example": ("cmd_example", "Write a built-in procedural sequence (twist_bar, cloth, walker)."),
    "render": ("cmd_io", "Render offscreen to a PNG (one frame or a filmstrip), a GIF or an MP4."),
    "deform": ("cmd_deform", "Deform one mesh with handles from a one-keyframe edit spec."),
    "edit": ("cmd_edit", "Edit a whole sequence from an edit spec (keyframes, handles) and propagate."),
    "footprints": ("cmd_footprints", "List the footprints (planted intervals) of foot handles as a table and JSON."),
    "pick": ("cmd_pick", "Vertices near a point (count, centroid, box) and the spec line for a sphere handle."),
    "groups": ("cmd_pick", "The named vertex groups: counts, centroids, boxes and the spec lines."),
    "studio": ("cmd_studio", "Edit a sequence in the browser: handles, keyframes, propagate, footprints, path; "
                             "save the spec."),
    "correspond": ("cmd_correspond", "Map a source mesh onto a target of other connectivity (markers + registration); "
                                     "optionally resample the target sequence."),
}
#: the command modules, in the order of COMMANDS
COMMAND_MODULES = list(dict.fromkeys(module for module, _ in COMMANDS.values()))


def _new_app() -> typer.Typer:
    new = typer.Typer(
        name="meshseq",
        help="Gradient-domain editing of deforming mesh sequences.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )
    new.callback()(_root)
    return new


def _version(value: bool):
    if value:
        print(f"meshseq {__version__}")
        raise typer.Exit(0)


def _root(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks of errors."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars or warnings."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
):
    state.debug = debug
    state.quiet = quiet
    if quiet:
        warnings.simplefilter("ignore")


def _listed(ctx: typer.Context):  # a command listed by ``meshseq --help``; running one loads its module instead
    raise AssertionError("a listed command runs through its module")  # pragma: no cover


def _command_of(argv: list[str]) -> str | None:
    """The command named in ``argv`` (the root takes flags only, so it is the first word that is not one)."""
    return next((a for a in argv if not a.startswith("-")), None)


def app_for(argv: list[str]) -> typer.Typer:
    """The typer app that runs ``argv``: with the module of its command only, or (no command, an unknown
    one) with every command listed from :data:`COMMANDS`, for the help and the error."""
    new = _new_app()
    name = _command_of(argv)
    if name in COMMANDS:
        importlib.import_module(f"{__package__}.{COMMANDS[name][0]}").register(new)
    else:
        for command, (_, help_line) in COMMANDS.items():
            new.command(command, help=help_line, add_help_option=False,
                        context_settings={"ignore_unknown_options": True, "allow_extra_args": True})(_listed)
    return new


#: the app as ``meshseq --help`` sees it (every command listed); a run builds its own with :func:`app_for`
app = app_for([])


def _format_warning(message, category, filename, lineno, line=None):
    return f"warning: {message}\n"


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    The command runs inside one output transaction (:func:`meshseq._fileutil.transaction`):
    its outputs appear together when it succeeds and none of them (no temporary either) when it
    fails or is stopped by SIGINT / SIGTERM / SIGHUP (exit status ``128 + signal``).
    """
    warnings.formatwarning = _format_warning
    numba_cache.request()  # this process is the command's: numba's cached kernels load without its full refresh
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
    argv = _hoist_global_flags(argv)

    try:
        with transaction():
            rv = app_for(argv)(args=argv, prog_name="meshseq", standalone_mode=False)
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
