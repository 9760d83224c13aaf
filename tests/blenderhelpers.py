"""Running Blender's Python (``.venv-blender``, ``bpy`` 5.0.1) from the tests in ``tests/blender``.

``from blenderhelpers import ROOT, run_blender`` (``tests/`` is on ``sys.path``: ``pythonpath`` in
pyproject.toml); the fixtures are in ``tests/blender/conftest.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLENDER_PY = ROOT / ".venv-blender" / "bin" / "python"
#: how long one Blender process may take (it takes about 10 s here)
BLENDER_TIMEOUT_S = 300


def unavailable() -> str | None:
    """Why Blender's Python cannot run here (None when it can)."""
    if not BLENDER_PY.exists():
        return "bpy not installed: run `make blender-venv` (.venv-blender, Python 3.11, bpy 5.0.1, ~1 GB)"
    p = subprocess.run([str(BLENDER_PY), "-c", "import bpy"], capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        return f"bpy does not import in .venv-blender: {(p.stderr.strip().splitlines() or ['?'])[-1][:120]}"
    return None


def run_blender(blender_python: Path, script: str, args: dict, workdir: Path) -> subprocess.CompletedProcess:
    """Run ``tests/blender/<script>`` in Blender's Python with ``args`` (JSON), a private user folder."""
    workdir.mkdir(parents=True, exist_ok=True)
    arg_file = workdir / "args.json"
    arg_file.write_text(json.dumps(args))
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(workdir / "blender_user"))
    env.pop("PYTHONPATH", None)
    p = subprocess.run([str(blender_python), str(ROOT / "tests" / "blender" / script), str(arg_file)],
                       capture_output=True, text=True, env=env, timeout=BLENDER_TIMEOUT_S, cwd=workdir)
    if p.returncode != 0:
        raise AssertionError(f"{script} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    return p
