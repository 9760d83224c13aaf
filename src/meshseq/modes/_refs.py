"""Sequences and files named in a mode's spec section (relative to the spec's folder)."""

from __future__ import annotations

from pathlib import Path

from .. import datasets
from ..core.errors import SpecError, UsageError
from ..io import load

__all__ = ["load_sequence_ref", "resolve", "check_names"]


def load_sequence_ref(ref: str, base_dir=None, key: str = ""):
    """A sequence named in a spec: a file path (relative to ``base_dir``) or ``dataset:NAME[?k=v&k=v]``.

    >>> load_sequence_ref("dataset:twist_bar?frames=3").n_frames
    3
    """
    if ref.startswith("dataset:"):
        name, _, query = ref.split(":", 1)[1].partition("?")
        params = {}
        for item in filter(None, query.split("&")):
            k, eq, v = item.partition("=")
            if not eq:
                raise SpecError(f"expected key=value parameters after '?', got {item!r}", key=key)
            try:
                params[k] = int(v)
            except ValueError:
                try:
                    params[k] = float(v)
                except ValueError:
                    params[k] = v
        try:
            return datasets.load(name, **params)
        except UsageError as e:
            raise SpecError(str(e), key=key) from None
    p = Path(ref)
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    if not p.exists():
        raise SpecError(f"sequence file {str(p)!r} not found", key=key)
    return load(p)


def resolve(path_str: str, base_dir) -> Path:
    """A file named in a spec, relative to ``base_dir`` unless absolute."""
    p = Path(path_str)
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    return p


def check_names(names, handles, key):
    """Every name is a handle of the spec, else a SpecError at ``key[i]``."""
    for i, n in enumerate(names):
        if n not in handles:
            have = ", ".join(sorted(handles)) or "none defined"
            raise SpecError(f"unknown handle {n!r} (expected one of: {have})", key=f"{key}[{i}]")
