"""``lazy_exports`` (the mode packages' PEP 562 ``__getattr__``): a function named like its submodule
(``footprints.locomotion``) is the function whatever was imported first; before, importing the submodule
(``import meshseq.modes.footprints.locomotion``, or ``meshseq.advanced``, which does) made the package's
attribute the submodule for the rest of the process."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

from meshseq.modes._registry import lazy_exports


@pytest.fixture
def package(tmp_path, monkeypatch, request):
    """A fresh package ``<name>`` with submodules ``thing`` (a function ``thing``, a helper ``other``) and
    ``plain`` (``value``), exported lazily the way the mode packages do."""
    name = f"lazypkg_{request.node.name[5:30]}"
    root = tmp_path / name
    root.mkdir()
    (root / "__init__.py").write_text(
        "from meshseq.modes._registry import lazy_exports\n"
        "__getattr__ = lazy_exports(__name__, {'.thing': ('thing', ('_helper', 'other')), '.plain': ('value',)})\n")
    (root / "thing.py").write_text("def thing():\n    return 'the function'\n\ndef other():\n    return 2\n")
    (root / "plain.py").write_text("value = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield name
    for m in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        del sys.modules[m]


def test_the_function_wins_when_the_submodule_is_imported_first(package):
    import importlib

    sub = importlib.import_module(f"{package}.thing")  # what `import pkg.thing` does: sets pkg.thing
    pkg = sys.modules[package]
    assert isinstance(sub, types.ModuleType)
    assert pkg.thing is sub.thing and pkg.thing() == "the function"
    assert pkg._helper is sub.other  # the other names of the submodule are bound at the same time
    assert sys.modules[f"{package}.thing"] is sub  # the submodule is still importable by name
    ns = {}
    exec(f"from {package}.thing import other\nimport {package}.thing as t", ns)
    assert ns["other"] is sub.other and ns["t"] is sub.thing


def test_the_function_wins_when_asked_for_first_and_plain_submodules_stay_modules(package):
    import importlib

    pkg = importlib.import_module(package)
    assert pkg.thing() == "the function"
    importlib.import_module(f"{package}.thing")  # importing it afterwards does not replace the function
    assert pkg.thing() == "the function"
    plain = importlib.import_module(f"{package}.plain")  # no export named `plain`: the submodule attribute
    assert pkg.plain is plain and pkg.value == 3
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        pkg.nothing


def test_a_package_without_a_same_named_export_keeps_its_module_class():
    mod = types.ModuleType("lazypkg_plain_class")
    sys.modules[mod.__name__] = mod
    try:
        lazy_exports(mod.__name__, {".a": ("b",)})
        assert type(mod) is types.ModuleType
    finally:
        del sys.modules[mod.__name__]


def test_footprints_locomotion_is_the_function_after_importing_the_submodule():
    """The footgun itself, in a fresh interpreter (in this one the import order is whatever ran before)."""
    code = ("import sys, meshseq.modes.footprints.locomotion; import meshseq.modes.footprints as fp; "
            "sub = sys.modules['meshseq.modes.footprints.locomotion']; "
            "print(fp.locomotion is sub.locomotion, callable(fp.locomotion), fp._run_section is sub.run)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "True True True"
