"""Fixtures of the command-line tests: run ``meshseq`` in-process, small sequences on disk."""

from __future__ import annotations

from pathlib import Path

import pytest
from clihelpers import Result, cube_sequence

from meshseq.cli.app import main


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
