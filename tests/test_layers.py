"""The import-linter layers contract of pyproject.toml holds, and the upper layers import their own
modules at the top only (no function-local imports hiding an upward or circular import)."""

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "meshseq"
#: the layers of issue #10's upper part: no function-local import of a meshseq module here
UPPER = ["spacetime", "modes", "spec", "pipeline.py"]


def _lint_imports() -> list[str]:
    exe = Path(sys.executable).with_name("lint-imports")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("lint-imports")
    if found is None:
        pytest.skip("import-linter is not installed (it is in the test extra: pip install -e '.[test]')")
    return [found]


def test_the_layers_contract_is_kept():
    res = subprocess.run(_lint_imports() + ["--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert re.search(r"meshseq layers .* KEPT", res.stdout), res.stdout[-2000:]


def test_a_broken_layer_is_caught(tmp_path):
    """The contract can fail: the spacetime layer importing the spec layer breaks it."""
    probe = SRC / "spacetime" / "_layer_probe.py"
    probe.write_text("from ..spec import load_spec  # deliberately upward\n")
    try:
        res = subprocess.run(_lint_imports() + ["--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    finally:
        probe.unlink()
    assert res.returncode != 0
    assert "meshseq.spacetime._layer_probe -> meshseq.spec" in res.stdout


def _local_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("meshseq")):
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno}")
                elif isinstance(node, ast.Import) and any(a.name.startswith("meshseq") for a in node.names):
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return out


def test_no_function_local_imports_of_meshseq_in_the_upper_layers():
    files = []
    for part in UPPER:
        p = SRC / part
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    found = [hit for f in files for hit in _local_imports(f)]
    assert not found, "function-local imports of meshseq modules: " + ", ".join(found)


def test_lazy_mode_exports_name_only_their_own_submodules():
    """The mode packages import their code on first use (``modes._registry.lazy_exports``, issue 15); what they
    import that way is named at the top of the package, and only its own submodules (``.name``): no upward or
    sideways import hides there."""
    found = {}
    for init in sorted((SRC / "modes").glob("*/__init__.py")) + [SRC / "modes" / "__init__.py"]:
        for node in ast.walk(ast.parse(init.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_exports":
                keys = [ast.literal_eval(k) for k in node.args[1].keys]
                found[init.parent.name] = keys
    assert set(found) == {"modes", "footprints", "path", "mixing", "filtering", "morphing"}
    bad = [(p, k) for p, keys in found.items() for k in keys if not (k.startswith(".") and k[1:].isidentifier())]
    assert not bad, bad
