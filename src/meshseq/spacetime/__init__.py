"""Spacetime editing of whole sequences (paper §3): handles, keyframes, propagation, trajectories, reconstruction.

Modules by step: :mod:`.options` (the Editor's options), :mod:`.handles` (selection, targets, the
lowering of a spec keyframe), :mod:`.transfer` (§3.2 control mesh transfer), :mod:`.keyframes` (ALS
at keyframes), :mod:`.interpolation` (keyframe weights, influence, outside modes), :mod:`.trajectory`
(§3.1, eq. 5), :mod:`.reconstruct` (eq. 1 per frame), :mod:`.report`, :mod:`.editor`.

This layer knows neither the edit spec (:mod:`meshseq.spec`) nor the §4 modes (:mod:`meshseq.modes`);
the one-call edit from a spec is :func:`meshseq.pipeline.edit`.
"""

from .editor import EditResult, Editor
from .handles import HandleTarget
from .options import EditorOptions
from .report import write_report

__all__ = ["HandleTarget", "Editor", "EditorOptions", "EditResult", "write_report"]
