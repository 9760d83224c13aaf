"""Faults from the environment: real signals mid-write, a full disk, read-only folders, failed second outputs.

The promise checked everywhere (docs/cli.md): a command that fails or is stopped leaves nothing it
created — no output, no temporary, no folder — and an output it was allowed to replace is intact.
"""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import meshseq
from clihelpers import ROOT, cube_sequence, data_path, interactive_signals, run_subprocess, snapshot

ELEPHANT = "elephant_gallop/elephant_gallop.npz"


def _listing(folder: Path) -> list[str]:
    """Every path below ``folder``, hidden ones included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _start(args, cwd, preexec_fn=None) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    return subprocess.Popen([sys.executable, "-m", "meshseq", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=interactive_signals(preexec_fn))


def _signal_mid_write(args, cwd: Path, sig: int, timeout: float = 120.0):
    """Start ``meshseq args``, wait until a temporary of the output exists, send ``sig``; (code, stderr)."""
    before = set(_listing(cwd))
    proc = _start(args, cwd)
    t0 = time.monotonic()
    try:
        while not any(name.startswith(".") and ".tmp" in name for name in set(_listing(cwd)) - before):
            if proc.poll() is not None:
                pytest.fail(f"the command ended before writing began: {proc.stderr.read()}")
            if time.monotonic() - t0 > timeout:
                pytest.fail("no temporary output appeared")
            time.sleep(0.02)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.slow
def test_signal_while_writing_an_obj_folder_exits_128_plus_signal_and_leaves_nothing(tmp_path, sig, code):
    rc, err = _signal_mid_write(["example", "walker", "--frames", "600", "-o", "frames/"], tmp_path, sig)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == code, err
    assert lines == [f"error: {'interrupted' if sig == signal.SIGINT else 'stopped'} by {signal.Signals(sig).name}"]
    assert _listing(tmp_path) == []


@pytest.mark.slow
@pytest.mark.realdata
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_while_converting_the_elephant_leaves_nothing(tmp_path, sig, code):
    src = data_path(ELEPHANT)
    rc, err = _signal_mid_write(["convert", src, "-o", "el_out/"], tmp_path, sig)
    assert rc == code, err
    assert err.strip().splitlines()[-1].startswith("error: ")
    assert _listing(tmp_path) == []


@pytest.mark.slow
def test_signal_keeps_an_output_it_was_replacing(tmp_path):
    old = tmp_path / "frames"
    meshseq.save(cube_sequence(), old)
    kept = snapshot(tmp_path)
    rc, _ = _signal_mid_write(["example", "walker", "--frames", "120", "-o", "frames", "--force"], tmp_path,
                              signal.SIGTERM)
    assert rc == 143
    assert snapshot(tmp_path) == kept and _listing(tmp_path) == sorted([*kept, "frames"])


def _file_size_limit(limit: int):
    def setup():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return setup


def _run_limited(args, cwd, limit):
    proc = _start(args, cwd, preexec_fn=_file_size_limit(limit))
    out, err = proc.communicate(timeout=120)
    return proc.returncode, [ln for ln in err.splitlines() if ln.strip()]


@pytest.mark.parametrize("out", ["c.npz", "c.obj", "frames/", "c.usda", "c.glb", "new/deeper/c.npz", "new/frame_%03d.obj"])
@pytest.mark.slow
def test_full_disk_gives_one_error_and_leaves_nothing(tmp_path, cube_npz, out):
    from meshseq import datasets

    src = tmp_path / "in" / "big.npz"
    meshseq.save(datasets.load("twist_bar", frames=4), src)   # 834 vertices: every output is > 8 kB
    kept = snapshot(tmp_path)
    args = ["convert", src, "-o", out] + (["--frames", "0"] if out.endswith((".obj", ".ply")) else [])
    rc, lines = _run_limited(args, tmp_path, 4096)
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("error: ") and "File too large" in lines[0], lines
    assert snapshot(tmp_path) == kept
    assert set(_listing(tmp_path)) == {"in", "in/cube.npz", "in/big.npz"}


@pytest.mark.slow
def test_full_disk_on_the_second_file_of_a_point_cache_leaves_neither(tmp_path):
    """``.pc2`` writes the cache and an ``.obj`` beside it: all or nothing."""
    seq = cube_sequence()
    big = seq.replace(vertices=np.repeat(seq.vertices, 100, axis=0))  # the .pc2 is ~38 kB, the .obj ~0.4 kB
    src = tmp_path / "big.npz"
    meshseq.save(big, src)
    rc, lines = _run_limited(["convert", src, "-o", "out.pc2"], tmp_path, 20_000)
    assert rc == 2 and len(lines) == 1 and "File too large" in lines[0], lines
    assert _listing(tmp_path) == ["big.npz"]


def test_failed_report_removes_the_output_it_wrote(tmp_path, cube_npz, cli, monkeypatch):
    """An edit whose --report cannot be written (a full disk there) keeps no output either."""
    from meshseq.spacetime import report as report_mod

    def full_disk(report, path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(report_mod, "write_report", full_disk)
    import meshseq.spacetime as st

    monkeypatch.setattr(st, "write_report", full_disk)
    spec = tmp_path / "s.toml"
    spec.write_text('version = 1\n[handles]\na = { vertices = [0] }\n[[keyframes]]\nframe = 1\n'
                    '[keyframes.handles]\na = { translate = [0, 0.1, 0] }\n')
    out = tmp_path / "o"
    r = cli("edit", cube_npz, spec, "-o", out / "e.npz", "--report", out / "r.json")
    assert r.code == 2 and r.err_lines == [f"error: {out / 'r.json'}: No space left on device"], r.err
    assert not out.exists()


def _unprivileged_folder():
    """``(folder, as_nobody)``: a folder the test may use, and the home for children run as ``nobody``
    (root ignores permissions, so as root the children run as ``nobody``; None: run as ourselves)."""
    import shutil
    import tempfile

    if os.geteuid() != 0:
        return Path(tempfile.mkdtemp()), None
    if shutil.which("setpriv") is None:
        pytest.skip("root writes into read-only folders and setpriv (util-linux) is missing to drop to nobody")
    d = Path(tempfile.mkdtemp(prefix="meshseq-ro-"))
    d.chmod(0o777)  # nobody writes here; mkdtemp's folder sits in /tmp, which nobody can reach
    home = d / "home"
    home.mkdir()
    home.chmod(0o777)
    return d, home


@pytest.mark.slow
def test_read_only_folder_for_the_report_keeps_no_output(cube_npz):
    import shutil

    work, nobody = _unprivileged_folder()
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    spec = ROOT / "examples" / "twist_bar.toml"
    try:
        bar = work / "bar.npz"
        assert run_subprocess("example", "twist_bar", "-o", bar, "--frames", "6").code == 0
        bar.chmod(0o644)
        r = run_subprocess("edit", bar, spec, "-o", work / "e.npz", "--report", ro / "r.json", as_nobody=nobody)
        assert r.code == 2 and len(r.err_lines) == 1 and "Permission denied" in r.err_lines[0], r.err
        assert sorted(p.name for p in work.iterdir() if p.name != "home") == ["bar.npz", "ro"]
        r = run_subprocess("convert", bar, "-o", ro / "x.npz", as_nobody=nobody)
        assert r.code == 2 and len(r.err_lines) == 1 and "Permission denied" in r.err_lines[0], r.err
        assert list(ro.iterdir()) == []
        # the control: the same edit into a writable folder succeeds as the same user
        r = run_subprocess("edit", bar, spec, "-o", work / "e.npz", as_nobody=nobody)
        assert r.code == 0 and (work / "e.npz").exists(), r.err
    finally:
        ro.chmod(0o755)
        shutil.rmtree(work, ignore_errors=True)
