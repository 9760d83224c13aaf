"""The marker machinery ``make test-fast`` relies on (tests/markerguard.py): file-name rules and the audit check."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import markerguard
from shared_data import DATA

TESTS = Path(__file__).resolve().parent


class _Item:
    """Just enough of a pytest item for :func:`markerguard.missing_markers`."""

    def __init__(self, *marks):
        self.marks = set(marks)

    def get_closest_marker(self, name):
        return name if name in self.marks else None


@pytest.mark.parametrize("rel, fixtures, expected", [
    ("io/test_io_realdata.py", (), ["realdata"]),
    ("spacetime/test_quality_realdata.py", (), ["realdata"]),
    ("studio/test_e2e_browser.py", (), ["browser"]),
    ("render/test_render.py", (), ["render"]),
    ("cli/test_cli_render.py", (), ["render"]),
    ("render/test_camera.py", (), []),
    ("blender/test_addon.py", ("blender_python", "tmp_path"), ["blender"]),
    ("blender/test_addon_core.py", ("tmp_path",), []),
    ("deform/test_als.py", ("rng",), []),
])
def test_auto_markers_by_file_and_fixture(rel, fixtures, expected):
    assert markerguard.auto_markers(TESTS / rel, fixtures) == expected


def test_every_test_file_name_is_unique_and_no_package_files():
    names = [p.name for p in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in set(names) if names.count(n) > 1)
    assert not list(TESTS.rglob("__init__.py")), "tests/ is imported by path (--import-mode=importlib)"


@pytest.fixture
def fake_data(tmp_path, monkeypatch):
    """A stand-in for ../shared/data (the checks need no real data)."""
    data = tmp_path / "shared" / "data"
    data.mkdir(parents=True)
    (data / "README.md").write_text("stand-in")
    monkeypatch.setattr(markerguard, "_DATA_PREFIX", os.path.realpath(data) + os.sep)
    saved = dict(markerguard.seen)
    yield data
    markerguard.seen.clear()
    markerguard.seen.update(saved)


def test_unmarked_read_of_real_data_is_caught(fake_data, tmp_path):
    """A read below ../shared/data is noticed (also through a symlink) and an unmarked test is named."""
    link = tmp_path / "link"
    link.symlink_to(fake_data)
    for path in (fake_data / "README.md", link / "README.md"):
        markerguard.seen.clear()
        path.read_bytes()
        assert markerguard.missing_markers(_Item()) == {"realdata": str(path)}
        assert markerguard.missing_markers(_Item("realdata")) == {}
    markerguard.seen.clear()
    (tmp_path / "x.txt").write_text("not real data")
    (tmp_path / "x.txt").read_text()
    assert markerguard.missing_markers(_Item()) == {}


def test_the_real_data_folder_is_the_one_tests_read():
    assert markerguard._DATA_PREFIX == os.path.realpath(DATA) + os.sep


def test_unmarked_blender_and_playwright_processes_are_caught(tmp_path):
    saved = dict(markerguard.seen)
    try:
        for prog, marker in ((tmp_path / ".venv-blender" / "bin" / "python", "blender"),
                             (tmp_path / "playwright" / "driver" / "node", "browser")):
            markerguard.seen.clear()
            prog.parent.mkdir(parents=True)
            prog.symlink_to(sys.executable)
            subprocess.run([str(prog), "-c", "pass"], check=True)
            assert markerguard.missing_markers(_Item()) == {marker: str(prog)}
            assert markerguard.missing_markers(_Item(marker)) == {}
    finally:
        markerguard.seen.clear()
        markerguard.seen.update(saved)


@pytest.mark.parametrize("markexpr, marks, ignored", [
    ("not realdata and not browser and not render and not blender and not slow", {"realdata"}, True),
    ("not realdata and not browser and not render and not blender and not slow", {"render"}, True),
    ("not slow", {"realdata"}, False),
    ("realdata or slow", {"browser"}, False),     # a slow test in a browser file is selected
    ("not (realdata and slow)", {"realdata"}, False),
    ("not browser", {"browser", "realdata"}, True),
])
def test_a_file_is_skipped_at_collection_only_when_none_of_its_tests_can_be_selected(markexpr, marks, ignored):
    assert markerguard._deselects_every_test(markexpr, set(marks)) is ignored


def test_a_child_process_given_a_real_data_path_is_caught(fake_data, tmp_path):
    markerguard.seen.clear()
    subprocess.run([sys.executable, "-c", "import sys", str(fake_data / "horse_gallop")], check=True)
    assert markerguard.missing_markers(_Item()) == {"realdata": str(fake_data / "horse_gallop")}
    markerguard.seen.clear()
    subprocess.run([sys.executable, "-c", "print('\\x00 is no path')", str(tmp_path)], check=True, capture_output=True)
    assert markerguard.missing_markers(_Item()) == {}
