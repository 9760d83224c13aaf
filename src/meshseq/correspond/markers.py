"""Marker files: named pairs of vertex ids, one on the source mesh and one on the target mesh.

TOML::

    # horse (source) -> elephant (target)
    [markers]
    nose = [4924, 10114]      # source vertex, target vertex
    tail_tip = [8428, 27377]

or the same as JSON: ``{"markers": {"nose": [4924, 10114], ...}}``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import FormatError
from ..core._fileutil import atomic_path

__all__ = ["Markers", "read_markers", "write_markers"]


@dataclass
class Markers:
    """Named vertex pairs.

    Attributes
    ----------
    names : list of str
    source : (k,) int64
    target : (k,) int64
    path : str
        The file they came from (named in errors).
    """

    names: list
    source: np.ndarray
    target: np.ndarray
    path: str = "markers"

    def check(self, n_source: int, n_target: int, where: str | None = None) -> None:
        """Raise :class:`FormatError` when an id is outside the meshes or a source vertex repeats."""
        where = where or self.path
        for name, s, t in zip(self.names, self.source, self.target):
            if not 0 <= s < n_source:
                raise FormatError(where, f"markers.{name}: source vertex {s} is outside 0..{n_source - 1}")
            if not 0 <= t < n_target:
                raise FormatError(where, f"markers.{name}: target vertex {t} is outside 0..{n_target - 1}")
        u, c = np.unique(self.source, return_counts=True)
        if np.any(c > 1):
            dup = [n for n, s in zip(self.names, self.source) if s in set(u[c > 1])]
            raise FormatError(where, f"markers {', '.join(dup)}: the same source vertex twice")


def read_markers(path) -> Markers:
    """Read a ``.toml`` or ``.json`` marker file (see the module docstring)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FormatError(p, "marker file not found") from None
    try:
        if p.suffix.lower() == ".json":
            import json

            data = json.loads(text)
        else:
            import tomllib

            data = tomllib.loads(text)
    except ValueError as e:  # json.JSONDecodeError and tomllib.TOMLDecodeError are ValueErrors
        raise FormatError(p, f"not valid {'JSON' if p.suffix.lower() == '.json' else 'TOML'}: {e}") from None
    table = data.get("markers") if isinstance(data, dict) else None
    if not isinstance(table, dict) or not table:
        raise FormatError(p, "expected a table 'markers' of name = [source vertex, target vertex]")
    names, src, tgt = [], [], []
    for name, pair in table.items():
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in pair)):
            raise FormatError(p, f"markers.{name}: expected [source vertex, target vertex] (two integers), got {pair!r}")
        names.append(str(name))
        src.append(pair[0])
        tgt.append(pair[1])
    m = Markers(names, np.array(src, np.int64), np.array(tgt, np.int64), str(p))
    if len(np.unique(m.source)) < len(m.source):  # check() names the repeated markers
        m.check(np.iinfo(np.int64).max, np.iinfo(np.int64).max, str(p))
    return m


def write_markers(path, markers: Markers, comment: str = "") -> None:
    """Write ``markers`` as TOML (atomically)."""
    lines = [f"# {c}" for c in comment.splitlines()] + ["[markers]"]
    lines += [f"{n} = [{int(s)}, {int(t)}]" for n, s, t in zip(markers.names, markers.source, markers.target)]
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n", encoding="utf-8")
