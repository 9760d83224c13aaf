"""The markers of the slow kinds of test: applied by file name and fixture, and checked while tests run.

``make test-fast`` deselects ``realdata``, ``browser``, ``render``, ``blender`` and ``slow``.  Besides a
module's own ``pytestmark``, :func:`auto_markers` gives

- ``realdata`` to ``test_*realdata*.py`` (they read ``../shared/data``),
- ``browser`` to ``test_*_browser.py`` (they drive headless Chromium),
- ``render`` to ``test_*render*.py`` (offscreen pyvista rendering),
- ``blender`` to the tests in ``tests/blender`` that take the ``blender_python`` fixture.

An audit hook watches every test: one that opens a file below ``../shared/data`` (``$MESHSEQ_DATA``)
or starts Playwright's driver or ``.venv-blender``'s Python without the matching marker fails in
teardown, naming the file or program.  The hooks are imported by ``tests/conftest.py``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from shared_data import DATA

TESTS = Path(__file__).resolve().parent


def auto_markers(path: Path, fixturenames=()) -> list[str]:
    """The markers a test gets from its file and its fixtures (besides what it declares)."""
    rel = Path(path).resolve().relative_to(TESTS)
    stem = rel.stem
    marks = []
    if "realdata" in stem:
        marks.append("realdata")
    if stem.endswith("_browser"):
        marks.append("browser")
    if "render" in stem:
        marks.append("render")
    if rel.parts[0] == "blender" and "blender_python" in fixturenames:
        marks.append("blender")
    return marks


def pytest_collection_modifyitems(config, items):
    for item in items:
        for name in auto_markers(Path(item.path), getattr(item, "fixturenames", ())):
            if item.get_closest_marker(name) is None:
                item.add_marker(name)


# -- what a test did, for the check against its markers ----------------------------------------------
seen: dict[str, str] = {}       # marker -> the first evidence in the current test


def _data_prefix() -> str:
    return os.path.realpath(DATA) + os.sep


def audit(event: str, args: tuple) -> None:
    """``sys.addaudithook`` callback: note real-data reads and Chromium / Blender processes."""
    if event == "open":
        if "realdata" in seen or not isinstance(args[0], (str, bytes, os.PathLike)):
            return
        p = os.fsdecode(args[0])
        full = p if os.path.isabs(p) else os.path.join(os.getcwd(), p)
        if os.path.realpath(full).startswith(_data_prefix()):
            seen["realdata"] = p
    elif event == "subprocess.Popen":
        exe, cmd = args[0], args[1]
        if exe is None:
            exe = cmd[0] if isinstance(cmd, (list, tuple)) and cmd else cmd
        prog = os.fsdecode(exe) if isinstance(exe, (str, bytes, os.PathLike)) else str(exe)
        if "playwright" in prog:
            seen.setdefault("browser", prog)
        elif ".venv-blender" in prog:
            seen.setdefault("blender", prog)


if not getattr(sys, "_meshseq_marker_audit", False):   # once per process
    sys.addaudithook(audit)
    sys._meshseq_marker_audit = True


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    seen.clear()


def missing_markers(item) -> dict[str, str]:
    """What the test did that its markers do not say: ``{marker: evidence}``."""
    return {k: v for k, v in seen.items() if item.get_closest_marker(k) is None}


def pytest_runtest_teardown(item):
    missing = missing_markers(item)
    seen.clear()
    if missing:
        what = "; ".join(f"it used {v}: mark it @pytest.mark.{k}" for k, v in missing.items())
        pytest.fail(f"{item.nodeid}: {what} (make test-fast deselects by these markers)", pytrace=False)
