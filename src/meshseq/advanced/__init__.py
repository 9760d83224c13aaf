"""Advanced editing modes (paper §4): footprints, terrains, path editing, mixing, filtering, morphing.

Each mode is a function over arrays and a :class:`~meshseq.MeshSequence`
(:func:`~meshseq.advanced.path.edit_path`, :func:`~meshseq.advanced.mixing.mix`,
:func:`~meshseq.advanced.filtering.filter_sequence`,
:func:`~meshseq.advanced.morphing.morph`, and footprint editing in
:mod:`meshseq.advanced.planting`), lowered onto keyframes of the spacetime
:class:`~meshseq.spacetime.Editor`.  :func:`apply` runs the advanced sections
of an edit spec; ``meshseq.spacetime.edit`` calls it when a spec has any.

Sections that combine: ``path`` and ``footprints`` (one pipeline: the path
transform first, then footprint edits and terrain placement, then one solve —
the paper's Fig. 1).  ``mixing``, ``filter`` and ``morph`` each run alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import SpecError

__all__ = ["apply", "locomotion", "load_sequence_ref"]


def load_sequence_ref(ref: str, base_dir=None, key: str = ""):
    """A sequence named in a spec: a file path (relative to ``base_dir``) or ``dataset:NAME[?k=v&k=v]``.

    >>> load_sequence_ref("dataset:twist_bar?frames=3").n_frames
    3
    """
    from ..core.errors import UsageError

    if ref.startswith("dataset:"):
        from .. import datasets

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
    from .. import load

    return load(p)


def _resolve(path_str: str, base_dir) -> Path:
    p = Path(path_str)
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    return p


def _check_names(names, handles, key):
    for i, n in enumerate(names):
        if n not in handles:
            have = ", ".join(sorted(handles)) or "none defined"
            raise SpecError(f"unknown handle {n!r} (expected one of: {have})", key=f"{key}[{i}]")


def _extra_targets(spec, seq_work, handles) -> dict:
    """The spec's own keyframes as (position, rotation) targets on the working sequence."""
    from ..spacetime.handles import HandleTarget

    out = {}
    for i, kf in enumerate(spec.keyframes):
        if kf.frame >= seq_work.n_frames:
            raise SpecError(f"frame {kf.frame} out of range for {seq_work.n_frames} frames", key=f"keyframes[{i}].frame")
        for name, t in kf.handles.items():
            ht = HandleTarget.from_spec(t)
            c = seq_work.vertices[kf.frame, handles[name]].mean(0)
            pos = ht.position if ht.position is not None else c + (ht.translate if ht.translate is not None else 0)
            out.setdefault(kf.frame, {})[name] = (np.asarray(pos, float), ht.rotation)
    return out


def _with_up(section, seq):
    """The section with ``up`` from the sequence (``seq.up``) unless the spec gave one: the one place it is defaulted."""
    if section is None or "up" in section.model_fields_set:
        return section
    return section.model_copy(update={"up": getattr(seq, "up", "+Y")})


def locomotion(seq, handles: dict, footprints=None, path=None, options=None, base_dir=None, extra_keyframes=None,
               spec=None, progress=None):
    """Path editing and/or footprint editing in one pipeline (Fig. 1 = path + terrain).

    Parameters
    ----------
    seq : MeshSequence
    handles : dict of str to (k,) int
    footprints : FootprintsSpec, optional
    path : PathSpec, optional
    options : dict, optional
        Editor options.
    base_dir : path, optional
        Folder for relative file names (path points, OBJ terrains).

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """
    from .curves import read_points
    from .footprints import detect_all
    from .path import transform_along_path, transform_footprints
    from .planting import body_motion, edit_footprints, foot_skate, ground_height, place_on_terrain, plant
    from .terrain import make_terrain

    path, footprints = (_with_up(sec, seq) for sec in (path, footprints))
    feet_names = list(dict.fromkeys((path.feet if path else []) + (footprints.handles if footprints else [])))
    if footprints:
        _check_names(footprints.handles, handles, "footprints.handles")
    if path:
        _check_names(path.feet, handles, "path.feet")
    detect = (footprints.detect if footprints else path.detect).model_dump()
    feet = {n: handles[n] for n in feet_names}
    fps0 = detect_all(seq, feet, **detect)
    report: dict = {"detected_footprints": {n: len(v) for n, v in fps0.items()}}
    seq_w, fps = seq, fps0
    if path is not None:
        pts = path.points if path.points is not None else read_points(_resolve(path.file, base_dir))
        seq_w, info = transform_along_path(seq, pts, path.up, path.smoothing, path.new_smoothing, path.timing)
        fps = transform_footprints(fps0, info)
        report["path"] = info.to_dict()
    new = fps
    if footprints is not None:
        new = edit_footprints(fps, footprints.edits)
        if footprints.terrain is not None:
            terr = make_terrain(footprints.terrain, up=footprints.up, base_dir=base_dir)
            g = ground_height(seq_w, footprints.up)
            new = place_on_terrain(new, terr, g, footprints.terrain_mode, footprints.align_normal,
                                   handles=footprints.handles)
            report["terrain"] = {"kind": footprints.terrain.kind, "original_ground": g}
        if footprints.body == "follow":
            Rb, tb = body_motion(seq_w, feet, fps, new, up=footprints.up)
            c = seq_w.vertices.mean(1)
            seq_w = seq_w.replace(vertices=np.einsum("kij,knj->kni", Rb, seq_w.vertices) + tb[:, None])
            moved = np.einsum("kij,kj->ki", Rb, c) + tb - c
            report["body_offset_max"] = float(np.linalg.norm(moved, axis=1).max())
            report["body_rotation_max_degrees"] = float(np.degrees(np.arccos(np.clip(
                (np.trace(Rb, axis1=1, axis2=2) - 1) / 2, -1, 1))).max())
    extra = dict(extra_keyframes or {})
    hold = list(dict.fromkeys((path.hold if path else []) + (footprints.hold if footprints else [])))
    if path:
        _check_names(path.hold, handles, "path.hold")
    if footprints:
        _check_names(footprints.hold, handles, "footprints.hold")
    for n in hold:
        if n in feet:
            raise SpecError(f"handle {n!r} is a foot; a held handle cannot also be planted",
                            key="path.hold" if path and n in path.hold else "footprints.hold")
        c = seq_w.vertices[:, handles[n]].mean(1)
        for k in range(seq_w.n_frames):
            extra.setdefault(k, {})[n] = (c[k], np.eye(3))
    if spec is not None and spec.keyframes:
        extra = {**extra, **_extra_targets(spec, seq_w, handles)}
    if not any(new.values()) and not extra:
        report["warning"] = "no footprints detected and no keyframes: the sequence is only moved rigidly"
        return seq_w, report
    out, solve_report = plant(seq_w, handles, new, options, extra_targets=extra, progress=progress)
    report.update(solve_report)
    report["footprints"] = {n: [f.to_dict() for f in v] for n, v in new.items()}
    report["foot_skate_max"] = {
        n: float(max((foot_skate(out, feet[n], f) for f in v), default=0.0)) for n, v in new.items()
    }
    return out, report


def apply(seq, spec, editor_options=None, base_dir=None, progress=None):
    """Run the advanced sections of an edit spec.

    Parameters
    ----------
    seq : MeshSequence
    spec : EditSpec, dict, or path
    editor_options : dict, optional
        Editor keyword arguments overriding ``spec.solver``; a ``base_dir`` entry
        sets the folder for relative file names in the spec.
    base_dir : path, optional
        Folder for relative file names (default: the current folder).

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """
    from ..spacetime.handles import select_handles
    from ..spacetime.spec import load_spec, solver_options

    spec = load_spec(spec)
    editor_options = dict(editor_options or {})
    base_dir = editor_options.pop("base_dir", None) or base_dir
    opts = solver_options(spec, base_dir, **editor_options)
    present = [k for k in ("footprints", "path", "mixing", "filter", "morph") if getattr(spec, k) is not None]
    if not present:
        raise SpecError("expected at least one advanced section (footprints, path, mixing, filter, morph)")
    alone = [k for k in present if k in ("mixing", "filter", "morph")]
    if alone and len(present) > 1:
        raise SpecError(f"sections {', '.join(present)} cannot be combined: {alone[0]} runs alone "
                        "(only path and footprints combine)", key=alone[0])
    if alone and spec.keyframes:
        raise SpecError(f"[[keyframes]] cannot be combined with [{alone[0]}] (it sets every frame itself); "
                        "only path and footprints take extra keyframes", key="keyframes")
    handles = select_handles(spec.handles, seq)
    mode = alone[0] if alone else "+".join(present)
    if spec.mixing is not None:
        out, report = _apply_mixing(seq, spec, handles, opts, base_dir, progress)
    elif spec.filter is not None:
        from .filtering import filter_sequence

        f = spec.filter
        names = f.handles if f.handles is not None else list(handles)
        _check_names(names, handles, "filter.handles")
        _check_names(f.feet, handles, "filter.feet")
        for n in f.feet:
            if n not in names:
                names.append(n)
        out, report = filter_sequence(seq, {n: handles[n] for n in names}, f.kind, f.sigma, f.strength, f.parents,
                                      f.feet, f.detect.model_dump(), f.filter_root, f.filter_rotations,
                                      f.blend_frames, opts, progress=progress)
    elif spec.morph is not None:
        out, report = _apply_morph(seq, spec, handles, base_dir)
    else:
        out, report = locomotion(seq, handles, spec.footprints, spec.path, opts, base_dir, spec=spec,
                                 progress=progress)
    report["advanced_mode"] = mode
    return out, report


def _apply_mixing(seq, spec, handles, opts, base_dir, progress):
    from ..spacetime.handles import select_handle
    from ..spacetime.spec import HandleSpec
    from .mixing import mix

    m = spec.mixing
    src = load_sequence_ref(m.source, base_dir, key="mixing.source")
    if m.source_frames:
        src = src.frames(m.source_frames)
    src_handles, pairs = {}, []
    for i, p in enumerate(m.pairs):
        if p.target not in handles:
            have = ", ".join(sorted(handles)) or "none defined"
            raise SpecError(f"unknown handle {p.target!r} (expected one of: {have})", key=f"mixing.pairs[{i}].target")
        if isinstance(p.source, str):
            sel = HandleSpec(group=p.source)
        else:
            sel = HandleSpec.model_validate(p.source.model_dump(exclude_none=True))
        name = f"source[{i}]"
        try:
            src_handles[name] = select_handle(name, sel, src)
        except SpecError as e:
            raise SpecError(str(e).split(": ", 1)[-1], key=f"mixing.pairs[{i}].source") from None
        pairs.append((name, p.target))
    return mix(seq, handles, src, src_handles, pairs, m.align, m.rotations, m.hold, opts, progress=progress)


def _apply_morph(seq, spec, handles, base_dir):
    from .morphing import morph, read_correspondence

    m = spec.morph
    tgt = load_sequence_ref(m.target, base_dir, key="morph.target")
    corr = read_correspondence(_resolve(m.correspondence, base_dir), seq.n_vertices) if m.correspondence else None
    if m.surface_map and m.correspondence:
        raise SpecError("expected surface_map or correspondence, not both", key="morph.surface_map")
    smap = None
    if m.surface_map:
        from ..correspond import SurfaceMap

        smap = SurfaceMap.load(_resolve(m.surface_map, base_dir))
    _check_names(m.feet, handles, "morph.feet")
    cons = []
    for i, c in enumerate(m.constraints):
        if c.handle not in handles:
            raise SpecError(f"unknown handle {c.handle!r}", key=f"morph.constraints[{i}].handle")
        cons.append((handles[c.handle], c.frames))
    align = m.align if isinstance(m.align, str) else np.asarray(m.align, float)
    return morph(seq, tgt, m.source_interval, m.target_interval, m.frames, align, corr,
                 {n: handles[n] for n in m.feet}, m.detect.model_dump(), cons, m.laplacian,
                 surface_map=smap, time_pairs=m.time_pairs, blend=m.blend)
