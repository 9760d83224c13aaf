"""The one entry point of an edit: a sequence and a spec in, the edited sequence and its report out.

``meshseq edit``, :func:`meshseq.edit` and the studio's replay all call :func:`edit_with_report`:
a spec with a §4 section goes to the modes' runners (:func:`meshseq.spec.run_sections`), any
other to an :class:`~meshseq.spacetime.editor.Editor` set up from the spec
(:func:`meshseq.spec.editor_from_spec`) and propagated.  Options given here (Editor option
names, ``None`` ignored, and ``base_dir`` = the folder of relative file names in the spec)
override the spec's ``[solver]``.
"""

from __future__ import annotations

from typing import Callable

from .core.sequence import MeshSequence
from .spec import editor_from_spec, load_spec, run_sections

__all__ = ["edit", "edit_with_report"]


def edit_with_report(seq: MeshSequence, spec, progress: Callable | None = None, report: bool = True,
                     quality: bool | None = None, **options) -> tuple[MeshSequence, dict]:
    """Edit a whole sequence from a spec; returns ``(sequence, report)``.

    ``quality`` (default: ``report``) adds the report's ``quality`` section (see
    :meth:`~meshseq.spacetime.editor.Editor.propagate`).
    """
    spec = load_spec(spec)
    if spec.has_advanced():
        return run_sections(seq, spec, options, progress=progress)
    base_dir = options.pop("base_dir", None)
    res = editor_from_spec(seq, spec, base_dir, **options).propagate(progress, report=report, quality=quality)
    return res.sequence, res.report


def edit(seq: MeshSequence, spec, progress: Callable | None = None, **options) -> MeshSequence:
    """Edit a whole sequence from an edit spec (path, dict, text or EditSpec); see :func:`edit_with_report`."""
    return edit_with_report(seq, spec, progress, report=False, **options)[0]
