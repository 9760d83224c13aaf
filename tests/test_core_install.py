"""A core install (numpy, scipy, pydantic) loads, edits from a spec and saves NPZ / PC2 / MDD / OBJ
(issue #10 item 5), and a missing extra elsewhere is a UsageError with the pip hint.

The subprocess installs a ``sys.meta_path`` blocker before importing meshseq, so every optional
extra is unimportable there even though the test environment has them all.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

#: the optional extras (top-level import names) a core install does not have
EXTRAS = ("numba", "typer", "click", "rich", "cholespy", "sksparse", "trimesh", "zarr", "pxr", "pygltflib",
          "pyvista", "vtk", "vtkmodules", "viser", "igl", "alembic", "imath", "imageio", "imageio_ffmpeg",
          "fast_simplification", "mutmut", "hypothesis", "playwright", "jsonschema")

PRELUDE = textwrap.dedent(f"""
    import importlib.abc, sys
    BLOCKED = set({EXTRAS!r})
    class _Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}} (blocked: core install)", name=name)
            return None
    sys.meta_path.insert(0, _Blocker())
""")


def _run(body: str, tmp_path) -> dict:
    code = PRELUDE + textwrap.dedent(body)
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_core_install_loads_edits_and_saves(tmp_path):
    out = _run("""
        import json, sys
        import numpy as np
        import meshseq
        from meshseq.core.jit import HAVE_NUMBA
        seq = meshseq.datasets.load("twist_bar", frames=6)
        meshseq.save(seq, "bar.npz")
        seq = meshseq.load("bar.npz")
        spec = {"version": 1, "solver": {"iterations": 3},
                "handles": {"bottom": {"group": "bottom"}, "top": {"group": "top"}},
                "keyframes": [{"frame": 0, "handles": {"top": {"translate": [0.5, 0.0, 0.0]}}}]}
        edited = meshseq.edit(seq, spec)
        res = {"numba": HAVE_NUMBA, "moved": float(np.abs(edited.vertices - seq.vertices).max()), "formats": {}}
        for path in ("out.npz", "out.pc2", "out.mdd", "out_obj/"):
            meshseq.save(edited, path)
            back = meshseq.load(path, faces="out.obj" if path.endswith((".pc2", ".mdd")) else None)
            res["formats"][path] = float(np.abs(back.vertices - edited.vertices).max())
        res["leaked"] = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
        print(json.dumps(res))
    """, tmp_path)
    assert out["numba"] is False and out["leaked"] == []
    assert out["moved"] > 0.1  # the handle moved by 0.5: the edit did something
    assert out["formats"]["out.npz"] == 0.0
    for path in ("out.pc2", "out.mdd"):  # float32 caches
        assert out["formats"][path] < 1e-5, path
    assert out["formats"]["out_obj/"] < 1e-5


def test_missing_extra_is_a_usage_error_with_the_pip_hint(tmp_path):
    out = _run("""
        import json
        import meshseq, meshseq.cli
        from meshseq.core.errors import UsageError
        seq = meshseq.datasets.load("twist_bar", frames=2)
        open("x.abc", "wb").close()
        res = {}
        for what, call in [
            ("usd", lambda: meshseq.save(seq, "x.usda")),
            ("gltf", lambda: meshseq.save(seq, "x.glb")),
            ("zarr", lambda: meshseq.save(seq, "x.zarr")),
            ("abc", lambda: meshseq.load("x.abc")),
            ("trimesh", lambda: seq.to_trimesh()),
            ("render", lambda: meshseq.render.save_image(seq, "x.png")),
        ]:
            try:
                call()
                res[what] = "no error"
            except UsageError as e:
                res[what] = str(e)
            except Exception as e:
                res[what] = f"{type(e).__name__}: {e}"
        import contextlib, io
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = meshseq.cli.main(["info", "x.abc"])
        res["cli"] = f"exit {code}: {err.getvalue().strip()}"
        print(json.dumps(res))
    """, tmp_path)
    assert out["cli"].startswith("exit 2: error: "), out["cli"]
    for what, message in out.items():
        assert "pip install" in message, (what, message)
