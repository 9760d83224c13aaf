"""Built-in procedural deforming mesh sequences: no download, deterministic, numpy + scipy only.

========== ============================================== ===========================
name       what                                           default size
========== ============================================== ===========================
twist_bar  box bar twisting about its long axis (Fig. 3)  834 v / 1664 f, 20 frames
cloth      flag on a pole, travelling waves, wrinkles     2601 v / 5000 f, 87 frames
walker     skinned 2/4/6-legged creature, planted feet    6774 v / 13544 f, 160 frames
========== ============================================== ===========================

Examples
--------
>>> from meshseq import datasets
>>> datasets.names()
['cloth', 'twist_bar', 'walker']
>>> datasets.load("twist_bar", frames=5).n_frames
5
"""

from __future__ import annotations

import inspect

from ..core.errors import UsageError
from ..core.sequence import MeshSequence
from .cloth import cloth
from .twist_bar import twist_bar
from .walker import walker, walker_leg_names, walker_stance

__all__ = ["load", "names", "params", "twist_bar", "cloth", "walker", "walker_stance", "walker_leg_names"]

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
