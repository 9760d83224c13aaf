"""Start-up cost of the command line (issue 15): ``meshseq --version`` imports neither typer nor numpy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_version_fast_path_prints_what_the_app_prints(capsys):
    from meshseq.cli import main as entry
    from meshseq.cli.app import main as app_main

    assert entry(["--version"]) == 0
    fast = capsys.readouterr().out
    assert app_main(["--version"]) == 0
    assert capsys.readouterr().out == fast == f"meshseq {__import__('meshseq').__version__}\n"


def test_version_and_package_import_stay_light():
    out = _run("import sys; from meshseq.cli import main; main(['--version']); "
               "print(sorted(m for m in ('numpy', 'typer', 'scipy') if m in sys.modules))")
    assert out.splitlines()[-1] == "[]"
    # the names of meshseq.sequence still resolve from the package, on first use
    assert _run("import meshseq; print(meshseq.MeshSequence.__name__, meshseq.validate_mesh.__name__)") == \
        "MeshSequence validate_mesh"


def test_other_arguments_go_to_the_app(capsys):
    from meshseq.cli import main as entry

    assert entry(["--debug", "--version"]) == 0  # not the fast path: typer's eager --version callback
    assert capsys.readouterr().out.startswith("meshseq ")


def test_plain_edit_imports_no_mode_dependencies():
    """``meshseq edit`` with ``[handles]`` and ``[[keyframes]]`` only: the spec layer reads the modes' section
    models, not their code (scipy.ndimage, scipy.interpolate, the built-in datasets: ~1 s of each start)."""
    heavy = ("scipy.ndimage", "scipy.interpolate", "meshseq.datasets", "meshseq.modes.signal", "meshseq.modes._solve",
             "meshseq.modes.footprints.locomotion", "meshseq.correspond")
    out = _run("import sys, meshseq.pipeline, meshseq.spec; "
               f"print(sorted(m for m in {heavy!r} if m in sys.modules))")
    assert out.splitlines()[-1] == "[]"
    # the mode functions still resolve from their packages on first use, and a function named like its
    # submodule (footprints.locomotion) stays the function
    out = _run("import meshseq.modes as modes; "
               "from meshseq.modes.footprints import locomotion, plant; from meshseq.modes import solve_targets; "
               "from meshseq.modes.morphing import morph; from meshseq.modes.footprints import detect; "
               "print(callable(locomotion), locomotion.__module__, plant.__name__, solve_targets.__name__, "
               "morph.__name__, detect.__name__, list(modes.SECTIONS))")
    assert out.splitlines()[-1] == ("True meshseq.modes.footprints.locomotion plant solve_targets morph "
                                    "meshseq.modes.footprints.detect ['footprints', 'path', 'mixing', 'filter', 'morph']")


@pytest.mark.slow
def test_plain_edit_process_loads_no_bar_no_coverage_and_not_numbas_compiler(tmp_path):
    """``meshseq edit`` in a new process with numba's cache warm (issue 15, the CLI's start-up): no
    rich.progress (no bar is shown without a terminal), no coverage (no coverage run is under way), and
    the cached kernels load without numba's compiler context (``numba.np.arraymath``, ``numba.cpython.rangeobj``
    ...: 0.27 CPU-s of the horse gallop x 420 command), with the same output as numba's own load."""
    pytest.importorskip("numba")
    import meshseq
    from meshseq.datasets import twist_bar

    src, out = tmp_path / "bar.npz", tmp_path / "out.npz"
    spec = Path(__file__).resolve().parents[2] / "examples" / "twist_bar.toml"
    meshseq.save(twist_bar(frames=6, cross_divisions=4, length_divisions=11), src)
    heavy = ("rich.progress", "numba.np.arraymath", "numba.cpython.rangeobj", "numba.np.random.generator_methods")
    code = ("import sys; pre = 'coverage' in sys.modules; from meshseq.cli.app import main; "
            f"rc = main(['--quiet', 'edit', {str(src)!r}, {str(spec)!r}, '-o', {str(out)!r}, '--force']); "
            "from meshseq.core import numba_cache; "
            f"print(rc, numba_cache.installed(), [m for m in {heavy!r} if m in sys.modules], "
            "pre or 'coverage' not in sys.modules)")
    # numba's own load first (it compiles and fills the cache where it is cold): its whole context comes in
    own = _run("from meshseq.core import numba_cache; numba_cache.request = lambda: False; " + code).splitlines()[-1]
    assert own.startswith("0 False [") and "numba.np.arraymath" in own
    first = meshseq.load(out).vertices
    assert _run(code).splitlines()[-1] == "0 True [] True"
    assert np.array_equal(meshseq.load(out).vertices, first)  # the same numbers as numba's own load
