"""The one record of the :class:`~meshseq.spacetime.editor.Editor`'s options.

Every option the Editor takes is a field of :class:`EditorOptions` (typed, ``Literal`` choices,
validated on construction with one-line :class:`~meshseq.errors.UsageError` messages).  The spec's
``[solver]`` table (:class:`meshseq.spec.models.SolverSpec`), the Editor, the §4 modes and the studio
all take and emit this record, so an option cannot be dropped by one of them on the way.

Examples
--------
>>> o = EditorOptions(weights="cotan", iterations=4)
>>> o.keyframe_init  # resolved: the linear start unless a control mesh is given
'linear'
>>> o.replace(iterations=2).iterations
2
>>> EditorOptions(outside="wrap")
Traceback (most recent call last):
...
meshseq.errors.UsageError: outside: expected one of 'hold', 'linear', 'none', got 'wrap'
>>> EditorOptions.from_dict({"iterations": 3, "colour": "red"})
Traceback (most recent call last):
...
meshseq.errors.UsageError: colour: unknown Editor option (expected one of: weights, keyframe_method, iterations, keyframe_init, refine_iterations, outside, propagation, chunk_frames, control_mesh, backend, handle_paths, volume, refine_target)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from ..core.errors import UsageError
from .refine import REFINE_TARGET

__all__ = ["EditorOptions", "OPTION_NAMES", "SPEC_OPTION_NAMES", "Weights", "KeyframeMethod", "KeyframeInit",
           "Outside", "Propagation", "HandlePaths", "Volume"]

Weights = Literal["uniform", "cotan"]
KeyframeMethod = Literal["als", "subspace", "linear", "two_pass"]
KeyframeInit = Literal["linear", "subspace"]
Outside = Literal["hold", "linear", "none"]
Propagation = Literal["rotations", "local_translation", "displacement"]
HandlePaths = Literal["rotations", "curve"]
Volume = Literal["offset", "none"]

#: the choices of every Literal field, for the validation messages (order as the messages have always listed them)
_CHOICES = {
    "weights": get_args(Weights),
    "keyframe_method": get_args(KeyframeMethod),
    "keyframe_init": get_args(KeyframeInit),
    "outside": get_args(Outside),
    "propagation": get_args(Propagation),
    "handle_paths": get_args(HandlePaths),
    "volume": get_args(Volume),
}
#: integer fields and their least value
_INTEGERS = {"iterations": 0, "refine_iterations": 0, "chunk_frames": 1}


@dataclass(frozen=True)
class EditorOptions:
    """Every option of the :class:`~meshseq.spacetime.editor.Editor` (see its docstring for their meaning).

    ``keyframe_init=None`` resolves on construction: ``"subspace"`` when ``control_mesh`` is given,
    else ``"linear"``.  ``control_mesh`` is a mesh file (path) or ``(Vc, Fc)`` arrays, as given; the
    Editor loads it.  ``backend`` is not a spec key (a property of the machine, not of the edit).
    """

    weights: Weights = "uniform"
    keyframe_method: KeyframeMethod = "als"
    iterations: int = 10
    keyframe_init: KeyframeInit | None = None
    refine_iterations: int = 0
    outside: Outside = "hold"
    propagation: Propagation = "rotations"
    chunk_frames: int = 32
    control_mesh: Any = None
    backend: str = "auto"
    handle_paths: HandlePaths = "rotations"
    volume: Volume = "none"
    refine_target: float = REFINE_TARGET

    def __post_init__(self):
        if self.keyframe_init is None:
            object.__setattr__(self, "keyframe_init", "subspace" if self.control_mesh is not None else "linear")
        for name, allowed in _CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                raise UsageError(f"{name}: expected one of {', '.join(map(repr, allowed))}, got {value!r}")
        for name, least in _INTEGERS.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
                raise UsageError(f"{name}: expected a {'positive' if least else 'non-negative'} integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        t = self.refine_target
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)) or not t >= 0:
            raise UsageError(f"refine_target: expected a non-negative number, got {t!r}")
        object.__setattr__(self, "refine_target", float(t))
        if not isinstance(self.backend, str):
            raise UsageError(f"backend: expected a backend name, got {self.backend!r}")

    # ------------------------------------------------------------------ conversions
    @classmethod
    def from_dict(cls, d: dict | None = None, **overrides) -> "EditorOptions":
        """Options from a dict of option names (``None`` values mean the default); an unknown name is a UsageError."""
        kw = {k: v for k, v in {**dict(d or {}), **overrides}.items() if v is not None}
        for k in kw:
            if k not in OPTION_NAMES:
                raise UsageError(f"{k}: unknown Editor option (expected one of: {', '.join(OPTION_NAMES)})")
        return cls(**kw)

    def replace(self, **changes) -> "EditorOptions":
        """A copy with some options changed (``None`` values are ignored), validated again.

        ``keyframe_init`` stays as it is (it was resolved when this record was made): to let a new
        ``control_mesh`` choose the start, build the record with :meth:`from_dict` from the merged dict."""
        changes = {k: v for k, v in changes.items() if v is not None}
        for k in changes:
            if k not in OPTION_NAMES:
                raise UsageError(f"{k}: unknown Editor option (expected one of: {', '.join(OPTION_NAMES)})")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Every option as a keyword argument of the Editor."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def to_spec(self) -> dict:
        """The ``[solver]`` table of a spec: every spec key (``control_mesh`` only when it names a file)."""
        out = {k: getattr(self, k) for k in SPEC_OPTION_NAMES if k != "control_mesh"}
        if isinstance(self.control_mesh, (str, Path)):
            out["control_mesh"] = str(self.control_mesh)
        return out


#: every option, in the Editor's keyword order
OPTION_NAMES = tuple(f.name for f in dataclasses.fields(EditorOptions))
#: the options a spec's ``[solver]`` table holds (``backend`` belongs to the machine, not to the edit)
SPEC_OPTION_NAMES = tuple(n for n in OPTION_NAMES if n != "backend")
