"""``meshseq studio``: serve the browser editor (:mod:`meshseq.studio`) for one sequence."""

from __future__ import annotations

import ipaddress
import sys
from pathlib import Path

import typer

from .. import datasets, io
from ..core.errors import UsageError
from ..studio.app import Studio
from ..studio.guard import is_loopback

__all__ = ["register"]

def _check_host(host: str) -> str:
    if is_loopback(host):
        return host
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not host or any(c in host for c in " /\\\t"):
            raise UsageError(f"--host: expected an IP address or host name, got {host!r}") from None
    return host


def studio(
    input: str = typer.Argument(..., metavar="IN",
                                help="Sequence file, folder/glob of OBJ frames, or a built-in name (walker, twist_bar, cloth)."),
    spec: Path | None = typer.Option(None, "--spec", help="Edit spec (TOML/JSON) to start from."),
    port: int = typer.Option(8080, "--port", help="TCP port (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host",
                             help="Interface to bind. Default 127.0.0.1 (this machine only); "
                                  "another address makes the editor reachable from the network."),
    faces: str | None = typer.Option(None, "--faces", help="Triangles for a .pc2/.mdd point cache."),
    fps: float | None = typer.Option(None, "--fps", help="Frames per second (overrides the file)."),
    up: str | None = typer.Option(None, "--up", help="Up axis of the input (+Y, +Z, ...; default: what the file says, else +Y): "
                                                     "the view, the ground and the footprint/path sections use it."),
    workdir: Path | None = typer.Option(None, "--workdir",
                                           help="Work folder: spec/export paths typed in the panel stay inside it (default: here)."),
    no_token: bool = typer.Option(False, "--no-token",
                                  help="Serve without the access token (loopback --host only; Host and Origin are still checked)."),
):
    """Edit a sequence in the browser: handles, keyframes, propagate, footprints, path; save the spec.

    Prints the URL (with its access token) and serves until Ctrl-C; opens no browser.
    """
    host = _check_host(host)
    if not 0 <= port <= 65535:
        raise UsageError(f"--port: expected 0..65535, got {port}")
    if no_token and not is_loopback(host):
        raise UsageError(f"--no-token: serving on {host} (beyond this machine) requires the access token")
    seq = io.load_input(input, faces=faces, fps=fps, up=up, builtins=datasets, strict=False)
    app = Studio(seq, spec=spec, host=host, port=port, workdir=workdir, input_name=seq.name or Path(input).name,
                 token=False if no_token else None)
    try:
        app.start()
        if not is_loopback(host):
            print(f"warning: serving on {host}: anyone who has the URL below (with its token) can use the editor "
                  f"and write files in {app.workdir}", file=sys.stderr)
        print(f"meshseq studio: {app.url}  ({seq.n_frames} frames, {seq.n_vertices} vertices; Ctrl-C stops)", flush=True)
    except KeyboardInterrupt:  # Ctrl-C (or SIGTERM) while starting stops it like Ctrl-C while serving
        app.stop()
    else:
        app.serve_forever()
    for line in app.stop_report:
        print(f"meshseq studio: {line}", file=sys.stderr)
    print("meshseq studio: stopped", file=sys.stderr)


def register(app) -> None:
    """Add ``studio`` to the typer app."""
    app.command("studio")(studio)
