"""Blender tests: they run Blender's own Python (``.venv-blender``, ``bpy`` 5.0.1) in a subprocess.

``make blender-venv`` (called by ``make test``) creates ``.venv-blender`` from
``blender/requirements.txt``; where it cannot (no Python 3.11, no network), every test here skips
with the one reason below.  One Blender process per test module (a module-scoped fixture).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from blenderhelpers import BLENDER_PY, ROOT, unavailable

#: the modules that need bpy are not collected without it; the summary says so in one line
UNAVAILABLE = unavailable()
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
