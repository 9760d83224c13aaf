"""The one seam between the advanced modes and the spacetime :class:`~meshseq.spacetime.Editor`.

Every mode reduces to: a (possibly transformed) input sequence, named handles,
and per keyframe a target pose (centroid position, rotation about the centroid
relative to the input at that frame) for some handles.  :func:`solve_targets`
hands that to the Editor and returns the edited sequence and its
report.
"""

from __future__ import annotations

import time

import numpy as np

from ..spacetime.editor import Editor
from ..spacetime.handles import HandleTarget
from ..spacetime.options import EditorOptions

__all__ = ["solve_targets", "editor_options"]


def editor_options(options) -> "EditorOptions":
    """``options`` as an :class:`~meshseq.spacetime.options.EditorOptions` (a record, a dict of option
    names or None: the defaults); every option reaches the Editor, an unknown name is a UsageError."""
    if isinstance(options, EditorOptions):
        return options
    return EditorOptions.from_dict(options)


def solve_targets(seq, handles: dict, targets: dict, options: dict | None = None, progress=None):
    """Set one keyframe per entry of ``targets`` and propagate.

    Parameters
    ----------
    seq : MeshSequence
        The sequence the Editor edits (the original, or a rigidly transformed one).
    handles : dict of str to (k,) int
    targets : dict of int to dict of str to (position, rotation)
        ``position`` (3,) is the absolute handle-centroid target, ``rotation`` (3, 3)
        (or None, solved) the rotation about the centroid relative to ``seq`` at that frame.
    options : EditorOptions or dict, optional
        The Editor's options (:func:`editor_options`).

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """

    t0 = time.perf_counter()
    ed = Editor(seq, {k: np.asarray(v, np.int64) for k, v in handles.items()}, options=editor_options(options))
    for f in sorted(targets):
        ed.set_keyframe(int(f), {
            name: HandleTarget(position=np.asarray(p, float), rotation=None if R is None else np.asarray(R, float))
            for name, (p, R) in targets[f].items()
        })
    res = ed.propagate(progress=progress) if progress is not None else ed.propagate()
    report = dict(getattr(res, "report", {}) or {})
    report.setdefault("advanced_solve_seconds", time.perf_counter() - t0)
    report["advanced_keyframes"] = len(targets)
    return res.sequence, report
