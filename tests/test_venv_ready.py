"""scripts/venv_ready.py: when the Makefile takes an existing venv as set up (instead of installing again)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from shared_data import ROOT

_spec = importlib.util.spec_from_file_location("venv_ready", ROOT / "scripts" / "venv_ready.py")
venv_ready = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(venv_ready)

_REAL = Path(importlib.util.find_spec("meshseq").origin).resolve()


@pytest.fixture
def checkout(tmp_path):
    """A checkout whose ``src`` is this one's (so meshseq counts as installed from it) and whose pyproject.toml
    the test writes."""
    if not _REAL.is_relative_to((ROOT / "src").resolve()):
        pytest.skip(f"meshseq is imported from {_REAL.parent}, not from this checkout's src/")
    (tmp_path / "src").symlink_to(ROOT / "src", target_is_directory=True)

    def write(deps=(), extras=None, scripts=None, name="meshseq"):
        extras = extras or {}
        lines = ["[project]", f'name = "{name}"', f"dependencies = {json.dumps(list(deps))}",
                 "[project.optional-dependencies]"]
        lines += [f"{k} = {json.dumps(v)}" for k, v in extras.items()]
        lines += ["[project.scripts]"] + [f'{k} = "{v}"' for k, v in (scripts or {"meshseq": "meshseq.cli:main"}).items()]
        (tmp_path / "pyproject.toml").write_text("\n".join(lines) + "\n")
        return tmp_path

    return write


def test_an_installed_set_counts_and_each_missing_piece_is_named(checkout):
    root = checkout(deps=["numpy>=1.0"], extras={"test": ["meshseq[fast]", "pytest>=7"], "fast": ["numpy"]})
    assert venv_ready.missing(["test"], root) is None
    # a requirement of an extra reached through meshseq[...] that is not installed
    root = checkout(extras={"test": ["meshseq[more]"], "more": ["meshseq-no-such-package>=1"]})
    assert venv_ready.missing(["test"], root) == \
        "meshseq-no-such-package is not installed (needed: meshseq-no-such-package>=1)"
    # installed at a version the specifier refuses (a new pin in pyproject.toml must reinstall)
    root = checkout(deps=["pytest>=999"])
    why = venv_ready.missing([], root)
    assert why is not None and why.startswith("pytest ") and why.endswith("pytest>=999 is needed")
    # a marker that does not apply is no requirement
    root = checkout(deps=['meshseq-no-such-package; python_version < "3"'])
    assert venv_ready.missing([], root) is None
    assert venv_ready.missing(["nope"], root) == "pyproject.toml has no extra 'nope'"
    # a console script added to pyproject.toml and not yet installed
    root = checkout(scripts={"meshseq": "meshseq.cli:main", "meshseq-new": "meshseq.cli:main"})
    assert venv_ready.missing([], root) == "console script(s) meshseq-new not installed (reinstall)"


def test_meshseq_from_another_checkout_does_not_count(tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "meshseq"\ndependencies = []\n')
    why = venv_ready.missing([], tmp_path)
    assert why is not None and why.startswith("meshseq is imported from ") and why.endswith(str(tmp_path / "src"))
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "meshseq-not-installed"\ndependencies = []\n')
    assert venv_ready.missing([], tmp_path) == "meshseq-not-installed is not installed"


def test_command_line_exit_codes(capsys):
    assert venv_ready.main([]) == 2
    assert capsys.readouterr().err.startswith("usage: venv_ready.py EXTRA")
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "venv_ready.py"), "no-such-extra"],
                         capture_output=True, text=True)
    assert bad.returncode == 1
    assert bad.stderr.strip().startswith("venv not ready for meshseq[no-such-extra]: ")
