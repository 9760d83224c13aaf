"""Blender tests: they run Blender's own Python (``.venv-blender``, ``bpy`` 5.0.1) in a subprocess.

``make blender-venv`` (called by ``make test``) creates ``.venv-blender`` from
``blender/requirements.txt``; where it cannot (no Python 3.11, no network), every test here skips
with the one reason below.  One Blender process per test module (a module-scoped fixture).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BLENDER_PY = ROOT / ".venv-blender" / "bin" / "python"
#: how long one Blender process may take (it takes about 10 s here)
BLENDER_TIMEOUT_S = 300


def _unavailable() -> str | None:
    """Why Blender's Python cannot run here (None when it can)."""
    if not BLENDER_PY.exists():
        return "bpy not installed: run `make blender-venv` (.venv-blender, Python 3.11, bpy 5.0.1, ~1 GB)"
    p = subprocess.run([str(BLENDER_PY), "-c", "import bpy"], capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        return f"bpy does not import in .venv-blender: {(p.stderr.strip().splitlines() or ['?'])[-1][:120]}"
    return None


#: the modules that need bpy are not collected without it; the summary says so in one line
UNAVAILABLE = _unavailable()
collect_ignore = ["test_addon.py", "test_reference_readers.py"] if UNAVAILABLE else []


def pytest_terminal_summary(terminalreporter):
    if UNAVAILABLE:
        terminalreporter.write_line(f"SKIPPED tests/blender (Blender tests): {UNAVAILABLE}")


@pytest.fixture(scope="session")
def blender_python() -> Path:
    """Blender's Python (the modules using it are not collected when it cannot run)."""
    if UNAVAILABLE:
        pytest.skip(UNAVAILABLE)
    return BLENDER_PY


@pytest.fixture(scope="session")
def addon_zip(tmp_path_factory) -> Path:
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from build_blender_addon import build
    finally:
        sys.path.pop(0)
    return build(tmp_path_factory.mktemp("addon"))


def run_blender(blender_python: Path, script: str, args: dict, workdir: Path) -> subprocess.CompletedProcess:
    """Run ``tests/blender/<script>`` in Blender's Python with ``args`` (JSON), a private user folder."""
    workdir.mkdir(parents=True, exist_ok=True)
    arg_file = workdir / "args.json"
    arg_file.write_text(json.dumps(args))
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(workdir / "blender_user"))
    env.pop("PYTHONPATH", None)
    p = subprocess.run([str(blender_python), str(Path(__file__).parent / script), str(arg_file)],
                       capture_output=True, text=True, env=env, timeout=BLENDER_TIMEOUT_S, cwd=workdir)
    if p.returncode != 0:
        raise AssertionError(f"{script} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p
