"""Helpers of the command-line tests: results, subprocess runs, small and corrupted files."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from meshseq import MeshSequence
from meshseq.cli.app import main

from shared_data import ROOT, data_path  # noqa: F401  (data_path re-exported for the cli tests)


@dataclass
class Result:
    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]


def interactive_signals(then=None):
    """A ``preexec_fn`` giving the child the default SIGINT, as a command typed at a terminal has.

    A test runner started in the background (``cmd &`` in a script) ignores SIGINT and its children
    inherit that; the command line keeps an inherited ``SIG_IGN`` on purpose (``nohup``), so a test
    of Ctrl-C must undo it for its own child.  ``then``: a further ``preexec_fn`` to run after."""
    import signal

    def setup():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if then is not None:
            then()

    return setup


def run_subprocess(*args, cwd=None, as_nobody: Path | None = None) -> Result:
    """``python -m meshseq ...`` in a child process (real exit status and stderr).

    ``as_nobody``: run it as the unprivileged user ``nobody`` (through ``setpriv``; for tests of file
    permissions, which root ignores), with that folder as its home and meshseq cache, and numba's kernels
    off (``MESHSEQ_NO_NUMBA=1``: the numpy paths give the same numbers; a fresh numba cache made the child
    compile every kernel, ~60 s of CPU, for tests about files).
    """
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    cmd = [sys.executable, "-m", "meshseq", *[str(a) for a in args]]
    if as_nobody is not None:
        env.update(HOME=str(as_nobody), NUMBA_CACHE_DIR=str(as_nobody / "numba"), MESHSEQ_CACHE_DIR="off",
                   MESHSEQ_NO_NUMBA="1")
        cmd = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env, timeout=240)
    return Result(p.returncode, p.stdout, p.stderr)


def cube_sequence(frames: int = 4) -> MeshSequence:
    """A unit cube (8 vertices, 12 triangles, closed) sliding along +x and squashing."""
    V = np.array([[x, y, z] for x in (0.0, 1) for y in (0.0, 1) for z in (0.0, 1)])
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.int64)
    Vs = np.stack([V * [1, 1 - 0.1 * t, 1] + [0.5 * t, 0, 0] for t in range(frames)])
    return MeshSequence(Vs, F, fps=12, name="cube")


def write_obj(path: Path, V, F) -> Path:
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(V, float)]
    lines += ["f " + " ".join(str(int(i) + 1) for i in f) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_pc2(path: Path, Vs) -> Path:
    Vs = np.asarray(Vs, "<f4")
    header = struct.pack("<12siiffi", b"POINTCACHE2\0", 1, Vs.shape[1], 0.0, 1.0, Vs.shape[0])
    path.write_bytes(header + Vs.tobytes())
    return path


def write_mdd(path: Path, Vs, fps: float = 25.0) -> Path:
    Vs = np.asarray(Vs, ">f4")
    T, n = Vs.shape[:2]
    times = (np.arange(T) / fps).astype(">f4")
    path.write_bytes(struct.pack(">ii", T, n) + times.tobytes() + Vs.tobytes())
    return path


def snapshot(folder: Path) -> dict:
    """Every file below ``folder`` with its bytes (to check that nothing was written or changed)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# -- fixtures (imported by the test modules) --------------------------------

@pytest.fixture
def cli(capsys):
    """``cli("info", path)`` runs ``meshseq info path`` in-process and returns a :class:`Result`."""

    def run(*args) -> Result:
        capsys.readouterr()
        code = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return Result(code, out, err)

    return run


@pytest.fixture
def cube_npz(tmp_path) -> Path:
    """A 4-frame cube sequence saved as ``cube.npz`` in its own folder."""
    import meshseq

    d = tmp_path / "in"
    d.mkdir()
    p = d / "cube.npz"
    meshseq.save(cube_sequence(), p)
    return p
