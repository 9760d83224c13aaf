"""Footprint editing and path editing in one pipeline (paper §4, Fig. 1: path + terrain).

:func:`locomotion` is the runner both the ``footprints`` and the ``path`` sections register
(they combine): the path transform first, then footprint edits and terrain placement, then one
solve of the planted footprints, held handles and the spec's own keyframes.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SpecError
from ...spacetime.handles import keyframe_targets
from .._refs import check_names, resolve
from ..path.curves import read_points
from ..path.edit import transform_along_path, transform_footprints
from .detect import detect_all
from .planting import body_motion, edit_footprints, foot_skate, ground_height, place_on_terrain, plant
from .terrain import make_terrain

__all__ = ["locomotion", "run"]


def _extra_targets(spec, seq_work, handles) -> dict:
    """The spec's own keyframes as (position, rotation) targets on the working sequence."""
    out = {}
    for frame, targets, _ in keyframe_targets(spec.keyframes, seq_work.n_frames):
        for name, ht in targets.items():
            c = seq_work.vertices[frame, handles[name]].mean(0)
            pos = ht.position if ht.position is not None else c + (ht.translate if ht.translate is not None else 0)
            out.setdefault(frame, {})[name] = (np.asarray(pos, float), ht.rotation)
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

    path, footprints = (_with_up(sec, seq) for sec in (path, footprints))
    feet_names = list(dict.fromkeys((path.feet if path else []) + (footprints.handles if footprints else [])))
    if footprints:
        check_names(footprints.handles, handles, "footprints.handles")
    if path:
        check_names(path.feet, handles, "path.feet")
    detect = (footprints.detect if footprints else path.detect).model_dump()
    feet = {n: handles[n] for n in feet_names}
    fps0 = detect_all(seq, feet, **detect)
    report: dict = {"detected_footprints": {n: len(v) for n, v in fps0.items()}}
    seq_w, fps = seq, fps0
    if path is not None:
        pts = path.points if path.points is not None else read_points(resolve(path.file, base_dir))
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
        check_names(path.hold, handles, "path.hold")
    if footprints:
        check_names(footprints.hold, handles, "footprints.hold")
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


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``footprints`` and ``path`` sections."""
    return locomotion(seq, handles, spec.footprints, spec.path, options, base_dir, spec=spec, progress=progress)
