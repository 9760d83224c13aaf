"""One mesh, one keyframe: the edit spec applied to a single mesh (paper §2 through the spec of §3).

``meshseq deform MESH SPEC`` calls :func:`deform_mesh`; the spec is the edit spec of
``meshseq edit`` (docs/edit-spec.md) with exactly one keyframe at frame 0.
"""

from __future__ import annotations

import time

import numpy as np

from ..deform import Anchor, HandleDeformer, Rigid
from ..core.errors import SpecError, UsageError
from ..core.sequence import MeshSequence, isolated_vertices
from ..spacetime.handles import HandleTarget, select_handles
from ..spacetime.reconstruct import FrameSystem
from .models import load_spec

__all__ = ["deform_mesh", "check_single"]

#: the hidden handle holding the vertices that are in no face (not a name a spec can use: TOML keys are text)
_ISOLATED = "\x00isolated"


def deform_mesh(seq: MeshSequence, spec) -> tuple[MeshSequence, dict]:
    """Deform one mesh with an edit spec holding one keyframe at frame 0 (what ``meshseq deform`` runs).

    The handles are solved with :class:`meshseq.deform.HandleDeformer` (paper §2).

    ``translate`` / ``position`` without ``rotate`` become an :class:`~meshseq.deform.Anchor` at the
    target centroid (rotation solved); with ``rotate`` a :class:`~meshseq.deform.Rigid` transform about
    the centroid.  Unlisted handles stay.  Returns ``(MeshSequence, report)``.
    """
    spec = load_spec(spec)
    check_single(spec, seq)
    kf = spec.keyframes[0]
    V = seq.vertices[0]
    handles = select_handles(spec.handles, seq)
    targets = {}
    for name, t in kf.handles.items():
        try:
            ht = HandleTarget.from_spec(t)
        except SpecError as e:
            raise SpecError(str(e).split(": ", 1)[-1], key=f"keyframes[0].handles.{name}.rotate") from None
        c = V[handles[name]].mean(axis=0)
        goal = ht.position if ht.position is not None else c + (ht.translate if ht.translate is not None else 0.0)
        if ht.solves_rotation:
            targets[name] = Anchor(position=goal)
        else:
            targets[name] = Rigid(rotation=ht.rotation, translation=goal - c, center=c)
    iso = np.flatnonzero(isolated_vertices(seq.faces, seq.n_vertices))
    held = dict(handles, **{_ISOLATED: iso}) if iso.size else handles  # held where they are, as meshseq edit does
    sol = spec.solver
    t0 = time.perf_counter()
    hd = HandleDeformer(V, seq.faces, held, sol.weights)
    t1 = time.perf_counter()
    if sol.keyframe_method == "als":
        # keyframe_init unset: the editor's default without a control mesh (None is not a start HandleDeformer knows)
        r = hd.solve(targets, iterations=sol.iterations, init=sol.keyframe_init or "linear")
    else:
        r = hd.solve(targets, iterations=0, init=sol.keyframe_method)
    t2 = time.perf_counter()
    U = r.vertices
    diag = float(np.linalg.norm(V.max(0) - V.min(0))) or 1.0
    err = 0.0
    for name, tg in targets.items():
        ids = handles[name]
        if isinstance(tg, Anchor):
            err = max(err, float(np.linalg.norm(U[ids].mean(axis=0) - tg.position)))
        else:
            R = np.eye(3) if tg.rotation is None else np.asarray(tg.rotation)
            goal = (V[ids] - tg.center) @ R.T + tg.center + tg.translation
            err = max(err, float(np.abs(U[ids] - goal).max()))
    con = np.concatenate(list(held.values()))
    dist = float(FrameSystem(seq.faces, seq.n_vertices, con, sol.weights).distortion(V[None], U[None])[0])
    report = {
        "vertices": int(seq.n_vertices), "faces": int(seq.n_faces),
        "handles": {k: int(v.size) for k, v in handles.items()},
        "solver": sol.model_dump(), "iterations": int(r.iterations), "energies": [float(e) for e in r.energies],
        "constraint_error": {"max": err / diag, "keyframe_targets": {"0": err / diag}},
        "distortion": {"max": dist, "per_frame": [dist]},
        "timings": {"factor": t1 - t0, "solve": t2 - t1, "total": t2 - t0},
    }
    return seq.replace(vertices=U[None]), report


def check_single(spec, seq) -> None:
    """The shape of a spec for :func:`deform_mesh`: one mesh, one keyframe at frame 0, handles, no advanced section.

    Raises
    ------
    SpecError, UsageError
    """
    if seq.n_frames != 1:
        raise UsageError(f"MESH: expected a single mesh (one frame), got {seq.n_frames} frames")
    if len(spec.keyframes) != 1:
        raise SpecError(f"expected exactly one keyframe for deform, got {len(spec.keyframes)}", key="keyframes")
    kf = spec.keyframes[0]
    if kf.frame != 0:
        raise SpecError(f"expected frame 0 (a single mesh), got {kf.frame}", key="keyframes[0].frame")
    if spec.has_advanced():
        raise SpecError("advanced sections need a sequence: use meshseq edit", key="keyframes")
    if not spec.handles:
        raise SpecError("expected at least one handle", key="handles")
