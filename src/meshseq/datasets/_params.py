"""Argument checks shared by the built-in sequences (one-line :class:`UsageError` messages)."""

from __future__ import annotations

import numbers

import numpy as np

from ..core.errors import UsageError

__all__ = ["check_int", "check_float", "smoothstep"]


def check_int(func: str, name: str, value, lo: int | None = None, hi: int | None = None, choices=None) -> int:
    """Return ``value`` as an int, or raise :class:`UsageError` naming ``func`` and ``name``.

    Parameters
    ----------
    func : str
        Public function the argument belongs to (``"walker"``).
    name : str
        Argument name.
    value : object
        What the caller gave.
    lo, hi : int, optional
        Inclusive bounds.
    choices : sequence of int, optional
        The only accepted values.
    """
    if choices is not None:
        expected = "one of " + ", ".join(str(c) for c in choices)
    elif lo is not None and hi is not None:
        expected = f"an integer in {lo}..{hi}"
    elif lo is not None:
        expected = f"an integer >= {lo}"
    else:
        expected = "an integer"
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if ok:
        v = int(value)
        ok = (choices is None or v in choices) and (lo is None or v >= lo) and (hi is None or v <= hi)
    if not ok:
        raise UsageError(f"{func}: {name}: expected {expected}, got {value!r}")
    return v


def check_float(
    func: str, name: str, value, lo: float | None = None, hi: float | None = None, lo_open: bool = False
) -> float:
    """Return ``value`` as a finite float within bounds, or raise :class:`UsageError`.

    ``lo_open`` makes the lower bound exclusive (``> lo`` instead of ``>= lo``).
    """
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"<= {hi:g}")
    expected = "a number" + (" " + " and ".join(parts) if parts else "")
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        v = float(value)
        ok = bool(np.isfinite(v))
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v <= hi
    if not ok:
        raise UsageError(f"{func}: {name}: expected {expected}, got {value!r}")
    return v


def smoothstep(x):
    """Cubic ease ``3x^2 - 2x^3`` of ``x`` clipped to [0, 1]; exactly 0 below and exactly 1 above."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
