"""The registry of the §4 modes' spec sections: each mode package registers its section here.

The spec layer (:mod:`meshseq.spec`) builds the ``EditSpec`` model from :data:`SECTIONS` and
dispatches a spec's sections to the registered runners, without naming a mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["Section", "SECTIONS", "register_section", "lazy_exports"]


@dataclass(frozen=True)
class Section:
    """One optional top-level spec table of a mode.

    ``model`` is its pydantic model; ``run(seq, spec, handles, options, base_dir, progress) ->
    (sequence, report)`` lowers the parsed spec onto the Editor.  A section that ``joins`` another
    has no runner of its own: it combines with that one and runs through its runner (``path``
    joins ``footprints``).  ``alone`` sections refuse other sections and ``[[keyframes]]``.
    """

    name: str
    model: type
    run: Callable | None = None
    alone: bool = False
    joins: str | None = None

    def runner(self) -> Callable:
        """The function that runs this section (the joined section's for a joining one)."""
        return SECTIONS[self.joins].run if self.joins else self.run


#: section name -> Section, in registration order (the order messages list them in)
SECTIONS: dict[str, Section] = {}


def register_section(name: str, model: type, run: Callable | None = None, alone: bool = False,
                     joins: str | None = None) -> Section:
    """Register (or replace) a mode's spec section: a runner, or the name of the section it ``joins``."""
    if (run is None) == (joins is None):
        raise ValueError(f"section {name!r}: give a runner or the section it joins, not both or neither")
    s = Section(name, model, run, alone, joins)
    SECTIONS[name] = s
    return s


def lazy_exports(package: str, modules: dict) -> Callable:
    """A module ``__getattr__`` (PEP 562) for a mode package: ``modules`` maps a submodule (``".detect"``)
    to the names the package exports from it (a name, or ``(name in the package, name in the submodule)``),
    imported on first use; the package's registered runner calls it for its section's code, so no
    function-local import hides what a mode imports (``tests/test_layers.py``).  Loading a submodule binds all of
    its names in the package; an unknown name raises ``AttributeError``, which lets ``from package import
    submodule`` import the submodule as usual.

    A name exported from the submodule of the same name (``footprints.locomotion``, the function of
    ``footprints/locomotion.py``) is the export whatever the order of imports: the package's class is
    switched to one whose ``__setattr__`` binds the submodule's names when the import system sets the
    submodule as the package's attribute (``import meshseq.modes.footprints.locomotion``, or ``from
    .locomotion import x`` anywhere), instead of the submodule.  The submodule itself stays in
    ``sys.modules`` (``importlib.import_module("meshseq.modes.footprints.locomotion")``)."""
    import importlib
    import sys
    import types

    pairs = {mod: [(n, n) if isinstance(n, str) else tuple(n) for n in names] for mod, names in modules.items()}
    where = {alias: mod for mod, names in pairs.items() for alias, _ in names}
    # submodule name -> its ``.name`` key, for the submodules that export a name equal to their own
    shadowed = {mod[1:]: mod for mod, names in pairs.items() if mod.startswith(".") and mod[1:] in dict(names)}
    if shadowed:
        pkg = sys.modules[package]

        class _Package(type(pkg)):
            def __setattr__(self, name, value):
                mod = shadowed.get(name)
                if mod is not None and isinstance(value, types.ModuleType) and value.__name__ == f"{package}.{name}":
                    for alias, attr in pairs[mod]:
                        vars(self)[alias] = getattr(value, attr)
                    return
                super().__setattr__(name, value)

        pkg.__class__ = _Package

    def __getattr__(name: str):
        mod = where.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        m = importlib.import_module(mod, package)
        ns = vars(sys.modules[package])
        for alias, attr in pairs[mod]:
            ns[alias] = getattr(m, attr)
        return ns[name]

    return __getattr__
