"""The markers of the slow kinds of test: applied by file name and fixture, and checked while tests run.

``make test-fast`` deselects ``realdata``, ``browser``, ``render``, ``blender`` and ``slow``.  Besides a
module's own ``pytestmark``, :func:`auto_markers` gives

- ``realdata`` to ``test_*realdata*.py`` (they read ``../shared/data``),
- ``browser`` to ``test_*_browser.py`` (they drive headless Chromium),
- ``render`` to ``test_*render*.py`` (offscreen pyvista rendering),
- ``blender`` to the tests in ``tests/blender`` that take the ``blender_python`` fixture.

An audit hook watches every test: one that opens a file below ``../shared/data`` (``$MESHSEQ_DATA``,
symlinks followed), passes such a path to a child process, or starts Playwright's driver or
``.venv-blender``'s Python without the matching marker fails in teardown, naming the file or program.
Rendering is not watched (a test that renders imports pyvista; keep such tests in a ``*render*`` file
or mark them).  Under ``-m``, a file whose name marks every test deselected is not imported at all.
The hooks are imported by ``tests/conftest.py``.
"""

from __future__ import annotations

import itertools
import os
import re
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


def _deselects_every_test(markexpr: str, marks: set[str]) -> bool:
    """True when ``-m markexpr`` is false for any test carrying ``marks``, whatever other markers it has."""
    try:
        from _pytest.mark.expression import Expression

        expr = Expression.compile(markexpr)
        others = sorted(set(re.findall(r"[A-Za-z_]\w*", markexpr)) - {"and", "or", "not"} - marks)
        if len(others) > 8:
            return False
        for k in range(len(others) + 1):
            for extra in itertools.combinations(others, k):
                on = marks | set(extra)
                if expr.evaluate(lambda name, /, **kw: name in on):
                    return False
        return True
    except Exception:  # private pytest API or an unusual expression: collect as usual
        return False


def pytest_ignore_collect(collection_path, config):
    """Do not even import a file whose name marks all its tests deselected (``make test-fast``: no pyvista,
    Playwright or offscreen probe at collection)."""
    markexpr = getattr(config.option, "markexpr", "")
    if not markexpr or collection_path.suffix != ".py" or not collection_path.name.startswith("test_"):
        return None
    try:
        marks = set(auto_markers(collection_path))
    except ValueError:  # outside tests/
        return None
    if marks and _deselects_every_test(markexpr, marks):
        return True
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        for name in auto_markers(Path(item.path), getattr(item, "fixturenames", ())):
            if item.get_closest_marker(name) is None:
                item.add_marker(name)


# -- what a test did, for the check against its markers ----------------------------------------------
seen: dict[str, str] = {}       # marker -> the first evidence in the current test


_DATA_PREFIX = os.path.realpath(DATA) + os.sep


def is_real_data(path) -> bool:
    """Whether ``path`` (absolute, or relative to the working folder; symlinks followed) is below ``DATA``."""
    return (os.path.realpath(os.fsdecode(path)) + os.sep).startswith(_DATA_PREFIX)


def audit(event: str, args: tuple) -> None:
    """``sys.addaudithook`` callback: note real-data reads and Chromium / Blender processes."""
    if event in ("open", "subprocess.Popen"):
        try:
            _note(event, args)
        except Exception:  # noqa: BLE001  (an audit hook must never break the audited call)
            pass


def _note(event: str, args: tuple) -> None:
    if event == "open":
        if "realdata" in seen or not isinstance(args[0], (str, bytes, os.PathLike)):
            return
        if is_real_data(args[0]):
            seen["realdata"] = os.fsdecode(args[0])
    elif event == "subprocess.Popen":
        exe, cmd = args[0], args[1]
        if exe is None:
            exe = cmd[0] if isinstance(cmd, (list, tuple)) and cmd else cmd
        prog = os.fsdecode(exe) if isinstance(exe, (str, bytes, os.PathLike)) else str(exe)
        if "realdata" not in seen:                       # a child process given a real-data path
            words = cmd if isinstance(cmd, (list, tuple)) else [cmd]
            for w in words:
                if isinstance(w, (str, bytes, os.PathLike)) and is_real_data(w):
                    seen["realdata"] = os.fsdecode(w)
                    break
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


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item, nextitem):
    result = yield                  # the fixtures are torn down first (their reads count too)
    missing = missing_markers(item)
    seen.clear()
    if missing:
        what = "; ".join(f"it used {v}: mark it @pytest.mark.{k}" for k, v in missing.items())
        pytest.fail(f"{item.nodeid}: {what} (make test-fast deselects by these markers)", pytrace=False)
    return result
