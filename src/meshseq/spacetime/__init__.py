"""Spacetime editing of whole sequences (paper §3): spec, keyframes, propagation, trajectories, reconstruction.

Modules by step: :mod:`.spec` (the edit spec), :mod:`.handles` (selection and targets),
:mod:`.transfer` (§3.2 control mesh transfer), :mod:`.keyframes` (ALS at keyframes),
:mod:`.interpolation` (keyframe weights, influence, outside modes), :mod:`.trajectory`
(§3.1, eq. 5), :mod:`.reconstruct` (eq. 1 per frame), :mod:`.report`, :mod:`.editor`,
:mod:`.single` (one mesh, one keyframe: ``meshseq deform``).
"""

from .editor import EditResult, Editor, edit, edit_with_report
from .handles import HandleTarget
from .report import write_report
from .single import deform_mesh
from .spec import EditSpec, load_spec, save_spec, spec_json_schema

__all__ = ["EditSpec", "load_spec", "save_spec", "spec_json_schema", "HandleTarget", "Editor", "EditResult",
           "edit", "edit_with_report", "write_report", "deform_mesh"]
