"""Lowering a parsed spec onto the library: Editor options, an Editor with its keyframes, the modes' sections.

* :func:`solver_options`: ``[solver]`` -> :class:`~meshseq.spacetime.options.EditorOptions`
  (``control_mesh`` resolved against the spec's folder);
* :func:`editor_from_spec` / :func:`editor_to_spec`: a spec with handles and keyframes <-> an
  :class:`~meshseq.spacetime.editor.Editor` (the keyframes through
  :func:`meshseq.spacetime.handles.keyframe_targets`, the one lowering of a spec keyframe);
* :func:`run_sections`: a spec with §4 sections handed to the runners the mode packages
  registered (:data:`meshseq.modes.SECTIONS`), with the combination rules.
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import SpecError
from ..core.sequence import MeshSequence
from ..modes import SECTIONS
from ..spacetime.editor import Editor
from ..spacetime.handles import keyframe_targets, select_handles
from ..spacetime.options import EditorOptions
from .models import SPEC_VERSION, EditSpec, load_spec

__all__ = ["solver_options", "editor_from_spec", "editor_to_spec", "run_sections"]


def solver_options(spec: EditSpec, base_dir=None, **overrides) -> EditorOptions:
    """The :class:`EditorOptions` of a spec: its ``[solver]`` table with ``control_mesh`` resolved against
    ``base_dir`` (the spec's folder; it must exist), then ``overrides`` (option names; None values ignored)."""
    kw = spec.solver.model_dump()
    if kw.get("control_mesh") is not None:
        cm = Path(kw["control_mesh"])
        if not cm.is_absolute() and base_dir is not None:
            cm = Path(base_dir) / cm
        if not cm.exists():
            raise SpecError(f"expected an existing mesh file, got {kw['control_mesh']!r}", key="solver.control_mesh")
        kw["control_mesh"] = cm
    return EditorOptions.from_dict(kw, **overrides)


def editor_from_spec(seq: MeshSequence, spec, base_dir=None, **options) -> Editor:
    """An Editor set up from a spec (path, dict, text or EditSpec) with its handles and keyframes;
    ``options`` (Editor option names) override ``[solver]``."""
    spec = load_spec(spec)
    handles = select_handles(spec.handles, seq)
    ed = Editor(seq, handles, options=solver_options(spec, base_dir, **options))
    for frame, targets, influence in keyframe_targets(spec.keyframes, seq.n_frames):
        ed.set_keyframe(frame, targets, influence)
    return ed


def editor_to_spec(ed: Editor) -> dict:
    """The edit as a spec dict; ``edit(seq, editor_to_spec(ed))`` reproduces ``ed.propagate()`` exactly."""
    kfs = []
    for f in ed.keyframes:
        targets, influence = ed.keyframe(f)
        d = {"frame": int(f)}
        if influence is not None:
            d["influence"] = [int(influence[0]), int(influence[1])]
        d["handles"] = {name: t.to_dict() for name, t in targets.items()}
        kfs.append(d)
    return {
        "version": SPEC_VERSION,
        "solver": ed.options.to_spec(),
        "handles": {name: {"vertices": [int(i) for i in ids]} for name, ids in ed.handles.items()},
        "keyframes": kfs,
    }


def run_sections(seq: MeshSequence, spec, options=None, base_dir=None, progress=None):
    """Run the §4 sections of an edit spec through the runners their modes registered.

    Parameters
    ----------
    seq : MeshSequence
    spec : EditSpec, dict, or path
    options : dict, optional
        Editor option names overriding ``spec.solver``; a ``base_dir`` entry sets the folder for
        relative file names in the spec.
    base_dir : path, optional
        Folder for relative file names (default: the current folder).

    Returns
    -------
    sequence : MeshSequence
    report : dict
        The runner's report with ``advanced_mode`` (``"footprints+path"``, ``"mixing"``, ...).
    """
    spec = load_spec(spec)
    options = dict(options or {})
    base_dir = options.pop("base_dir", None) or base_dir
    opts = solver_options(spec, base_dir, **options)
    present = spec.sections()
    if not present:
        raise SpecError(f"expected at least one advanced section ({', '.join(SECTIONS)})")
    alone = [k for k in present if SECTIONS[k].alone]
    combining = " and ".join(reversed([k for k in SECTIONS if not SECTIONS[k].alone]))  # "path and footprints"
    if alone and len(present) > 1:
        raise SpecError(f"sections {', '.join(present)} cannot be combined: {alone[0]} runs alone "
                        f"(only {combining} combine)", key=alone[0])
    if alone and spec.keyframes:
        raise SpecError(f"[[keyframes]] cannot be combined with [{alone[0]}] (it sets every frame itself); "
                        f"only {combining} take extra keyframes", key="keyframes")
    handles = select_handles(spec.handles, seq)
    mode = alone[0] if alone else "+".join(present)
    out, report = SECTIONS[present[0]].runner()(seq, spec, handles, opts, base_dir, progress)
    report["advanced_mode"] = mode
    return out, report
