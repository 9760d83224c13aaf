"""Is this venv already set up for ``make``?  ``python scripts/venv_ready.py EXTRA [EXTRA ...]`` exits 0 when
the running interpreter has meshseq installed (editable) from this checkout, its console scripts, and every
requirement of ``pyproject.toml``'s core dependencies and of the named extras (``meshseq[...]`` self-references
followed) installed at a version the specifier allows; otherwise it prints the first thing missing and
exits 1.

The Makefile asks this before it (re)installs: a venv made by hand (``python3 -m venv .venv && pip install
-e ".[test]"``) then counts as set up although it has no ``.venv/.test`` marker, and ``make test`` neither
rebuilds it nor runs ``install-system-deps.sh``.  Best-effort extras (``cholmod``) are not asked for.
Standard library only, plus ``packaging`` when the venv has it (pytest depends on it); without it the venv
does not count as set up and the Makefile installs as before.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def missing(extras: list[str], root: Path = ROOT) -> str | None:
    """The first reason the running interpreter's environment is not set up for ``extras``; None when it is."""
    import importlib.metadata as md

    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        return "no tomllib (Python < 3.11)"
    try:
        from packaging.requirements import Requirement
    except ModuleNotFoundError:
        return "no 'packaging' in the venv"
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    name = project["name"]
    try:
        dist = md.distribution(name)
    except md.PackageNotFoundError:
        return f"{name} is not installed"
    # installed from this checkout (an editable install's package resolves under <root>/src)
    try:
        import importlib.util
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is None or spec.origin is None:
        return f"{name} is not importable"
    if not Path(spec.origin).resolve().is_relative_to((root / "src").resolve()):
        return f"{name} is imported from {Path(spec.origin).parent}, not from {root / 'src'}"
    scripts = set(project.get("scripts", {}))
    have = {ep.name for ep in dist.entry_points if ep.group == "console_scripts"}
    if scripts - have:
        return f"console script(s) {', '.join(sorted(scripts - have))} not installed (reinstall)"
    optional = project.get("optional-dependencies", {})
    reqs, seen, todo = list(project.get("dependencies", [])), set(), list(extras)
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        if extra not in optional:
            return f"pyproject.toml has no extra {extra!r}"
        for line in optional[extra]:
            r = Requirement(line)
            if r.name == name:  # meshseq[fast,cli,...]
                todo.extend(r.extras)
            else:
                reqs.append(line)
    for line in reqs:
        r = Requirement(line)
        if r.marker is not None and not r.marker.evaluate():
            continue
        try:
            version = md.version(r.name)
        except md.PackageNotFoundError:
            return f"{r.name} is not installed (needed: {line})"
        if r.specifier and not r.specifier.contains(version, prereleases=True):
            return f"{r.name} {version} is installed, {line} is needed"
    return None


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: venv_ready.py EXTRA [EXTRA ...]", file=sys.stderr)
        return 2
    why = missing(argv)
    if why is not None:
        print(f"venv not ready for meshseq[{','.join(argv)}]: {why}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
