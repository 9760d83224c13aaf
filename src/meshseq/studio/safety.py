"""What the studio does with strings that come from the browser or from a spec.

- :func:`resolve_in`: a path typed in the panel is a path *inside the work folder*; absolute
  paths, ``..`` and symbolic links that lead out are refused before anything is read or
  written.
- :func:`md_escape`: text shown in viser's markdown (handle names, file names, messages) is
  escaped so it shows as typed.  viser rewrites ``![alt](path)`` in markdown into an image it
  reads *on the server* and sends to every client, so an unescaped name like
  ``![x](/etc/…png)`` would read files; escaped, no ``![`` survives.
- :func:`parse_number`: the numbers typed in the panel's text fields (``1e-3``, ``-5e-3``,
  ``0.25``), refused with a message when they are not finite numbers in range.
"""

from __future__ import annotations

import math
import string
from pathlib import Path

from ..core.errors import UsageError

__all__ = ["md_escape", "parse_number", "parse_vector", "resolve_in"]

_PUNCT = frozenset(string.punctuation)


def md_escape(text) -> str:
    """``text`` as literal markdown: every ASCII punctuation character backslash-escaped,
    line breaks as spaces (CommonMark allows escaping any ASCII punctuation).

    Examples
    --------
    >>> print(md_escape("![x](a.png)"))
    \\!\\[x\\]\\(a\\.png\\)
    >>> print(md_escape("a_b *c*"))
    a\\_b \\*c\\*
    """
    out = []
    for c in str(text):
        if c in "\r\n\t":
            out.append(" ")
        elif c in _PUNCT:
            out.append("\\" + c)
        else:
            out.append(c)
    return "".join(out)


def resolve_in(workdir, text, what: str = "path") -> Path:
    """The file ``text`` (typed in the panel) inside ``workdir``, resolved.

    Raises
    ------
    UsageError
        Empty, absolute, with ``..``, leading out of ``workdir`` through a symbolic link,
        naming the work folder itself, or in a folder that does not exist.
    """
    t = str(text).strip()
    if not t or t == ".":
        raise UsageError(f"{what}: expected a file name, got nothing")
    if "\x00" in t:
        raise UsageError(f"{what}: expected a file name, got a NUL character")
    p = Path(t)
    if p.is_absolute() or p.drive or t.startswith("~"):
        raise UsageError(f"{what}: expected a path inside the work folder, got the absolute path {t!r}")
    if ".." in p.parts:
        raise UsageError(f"{what}: expected a path inside the work folder, got {t!r} (with '..')")
    root = Path(workdir).resolve()
    full = (root / p).resolve()  # follows symbolic links, existing or not
    if full == root or not full.is_relative_to(root):
        raise UsageError(f"{what}: {t!r} leads outside the work folder (a symbolic link?)")
    if not full.parent.is_dir():
        raise UsageError(f"{what}: the folder {full.parent.relative_to(root).as_posix()!r} does not exist "
                         "in the work folder")
    return full


def parse_number(text, what: str, lo: float | None = None, hi: float | None = None,
                 integer: bool = False) -> float:
    """A finite number from a panel field, in ``[lo, hi]``; ``1e-3`` and ``-5E-3`` are numbers.

    Raises
    ------
    UsageError
        Not a number, not finite, out of range, or not an integer when ``integer``.
    """
    t = str(text).strip().replace("\u2212", "-")  # a typographic minus
    try:
        v = float(t)
    except ValueError:
        raise UsageError(f"{what}: expected a number such as 0.25 or 1e-3, got {t!r}") from None
    if not math.isfinite(v):
        raise UsageError(f"{what}: expected a finite number, got {t!r}")
    if integer and v != int(v):
        raise UsageError(f"{what}: expected a whole number, got {t!r}")
    if lo is not None and v < lo or hi is not None and v > hi:
        rng = f"{lo:g}..{hi:g}" if lo is not None and hi is not None else (f">= {lo:g}" if lo is not None else f"<= {hi:g}")
        raise UsageError(f"{what}: expected {rng}, got {t}")
    return int(v) if integer else v


def parse_vector(text, what: str, n: int = 3, bound: float | None = None) -> list[float]:
    """``n`` numbers separated by spaces or commas (``"0.1, 0, -2e-3"``)."""
    parts = [p for p in str(text).replace(",", " ").split() if p]
    if len(parts) != n:
        raise UsageError(f"{what}: expected {n} numbers separated by spaces or commas, got {str(text).strip()!r}")
    lo, hi = (-bound, bound) if bound is not None else (None, None)
    return [parse_number(p, what, lo, hi) for p in parts]
