"""The registry of built-in sequences: names, parameters and ``load`` by name (re-exported by the package)."""

from __future__ import annotations

import inspect

from ..core.errors import UsageError
from ..core.sequence import MeshSequence
from .cloth import cloth
from .twist_bar import twist_bar
from .walker import walker

__all__ = ["load", "names", "params"]

_REGISTRY = {"twist_bar": twist_bar, "cloth": cloth, "walker": walker}


def names() -> list[str]:
    """Names of the built-in sequences, sorted."""
    return sorted(_REGISTRY)


def params(name: str) -> dict:
    """Parameters of a built-in sequence and their defaults, ``{param: default}``."""
    fn = _lookup(name)
    return {k: p.default for k, p in inspect.signature(fn).parameters.items()}


def _lookup(name):
    if not isinstance(name, str) or name not in _REGISTRY:
        raise UsageError(f"datasets: unknown sequence {name!r} (expected one of {', '.join(names())})")
    return _REGISTRY[name]


def load(name: str, **params_) -> MeshSequence:
    """Generate a built-in sequence by name.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    **params_
        Keyword arguments of that sequence's function (see :func:`params`).

    Raises
    ------
    UsageError
        Unknown name, unknown parameter or bad value; the message lists the
        valid names or parameters.
    """
    fn = _lookup(name)
    valid = list(inspect.signature(fn).parameters)
    unknown = [k for k in params_ if k not in valid]
    if unknown:
        raise UsageError(
            f"datasets.load({name!r}): unknown parameter {unknown[0]!r} (expected one of {', '.join(valid)})"
        )
    return fn(**params_)
