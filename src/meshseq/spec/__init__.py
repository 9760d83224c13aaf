"""The edit spec layer: models (:mod:`.models`), loading and saving, and lowering onto the library.

Above :mod:`meshseq.modes` and :mod:`meshseq.spacetime`; below :mod:`meshseq.pipeline` and the
CLI / studio.  The §4 sections are not named here: the mode packages register them
(:data:`meshseq.modes.SECTIONS`) and :class:`~.models.EditSpec` holds one optional table per
registered section.  :mod:`.lowering` turns a parsed spec into Editor options, an Editor with
keyframes, or the modes' runs; :mod:`.single` is the one-mesh spec of ``meshseq deform``;
:mod:`.stream` the chunked ``meshseq edit --stream``.
"""

from .lowering import editor_from_spec, editor_to_spec, run_sections, solver_options
from .models import (ADVANCED_SECTIONS, SPEC_VERSION, EditSpec, HandleSpec, HandleTargetSpec, KeyframeSpec,
                     RotateSpec, SolverSpec, SphereSpec, check_spec_against, dumps_toml, load_spec, save_spec,
                     spec_json_schema)
from .single import check_single, deform_mesh

__all__ = ["EditSpec", "SolverSpec", "HandleSpec", "SphereSpec", "KeyframeSpec", "HandleTargetSpec", "RotateSpec",
           "load_spec", "save_spec", "spec_json_schema", "check_spec_against", "dumps_toml", "SPEC_VERSION",
           "ADVANCED_SECTIONS", "solver_options", "editor_from_spec", "editor_to_spec", "run_sections",
           "deform_mesh", "check_single"]
