"""Footprint editing (paper §4.1): edit planted footprints, put them on a terrain, solve with them as keyframes.

The steps, each a function:

1. :func:`~meshseq.advanced.footprints.detect_footprints` finds the footprints;
2. :func:`edit_footprints` moves / rotates single footprints or all of a handle's;
3. :func:`place_on_terrain` projects (or places) them on a terrain, turning each
   so its up axis follows the terrain normal;
4. :func:`body_motion` — what the body does: it follows the change of the
   footprints, interpolated in time (a creature walking up stairs climbs, and
   leans into the climb, rather than stretching its legs); the input frames are
   moved by it before solving;
5. :func:`footprint_targets` turns every footprint frame into a keyframe target
   (the foot handle at its planted pose), and :func:`plant` runs the spacetime
   Editor on them.

Choices (documented in ``docs/advanced.md``): the original ground is the
lowest point of the whole sequence along up; ``project`` keeps each footprint's
clearance above that ground (its lowest vertex stays as high above the new
surface as it was above the old), ``place`` puts the lowest vertex on the
surface; both test every vertex of the foot, so a foot straddling a stair edge
rests on the higher tread and never sinks in.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...core.errors import SpecError
from .detect import Footprint, handle_trajectory
from ..signal import gaussian_smooth
from ..transforms import axis_angle_matrix, rotation_between, similarity_fit, up_basis
from ..sections import FootprintEdit
from ...rotations.quaternion import log_to_matrix, make_sign_continuous, matrix_to_quat_wxyz, quat_log
from .._solve import solve_targets

__all__ = ["edit_footprints", "place_on_terrain", "body_offsets", "body_motion", "footprint_targets", "plant", "ground_height",
           "transform_footprint"]


def ground_height(seq, up: str = "+Y") -> float:
    """The original ground: the lowest vertex of the whole sequence along ``up``."""
    u, _, _ = up_basis(up)
    return float((seq.vertices @ u).min())


def transform_footprint(fp: Footprint, R=None, t=None, about=None) -> Footprint:
    """The footprint rotated by ``R`` about ``about`` (its centre by default), then translated by ``t``."""
    R = np.eye(3) if R is None else np.asarray(R, float)
    t = np.zeros(3) if t is None else np.asarray(t, float)
    c = fp.position if about is None else np.asarray(about, float)
    V = (fp.vertices - c) @ R.T + c + t
    return replace(fp, position=V.mean(0), rotation=R @ fp.rotation, vertices=V)


def edit_footprints(footprints: dict, edits, key: str = "footprints.edits") -> dict:
    """Apply :class:`~meshseq.advanced.schema.FootprintEdit` s (translate / position / rotate).

    Parameters
    ----------
    footprints : dict of str to list of Footprint
    edits : list of FootprintEdit (or dicts)

    Returns
    -------
    dict of str to list of Footprint
        New footprints (the input is not changed).
    """

    out = {k: list(v) for k, v in footprints.items()}
    for i, e in enumerate(edits):
        if isinstance(e, dict):
            e = FootprintEdit(**e)
        if e.handle not in out:
            raise SpecError(f"unknown foot handle {e.handle!r} (expected one of: {', '.join(sorted(out))})",
                            key=f"{key}[{i}].handle")
        fps = out[e.handle]
        if e.index is not None and e.index >= len(fps):
            raise SpecError(f"footprint index {e.index} out of range: handle {e.handle!r} has {len(fps)} footprints",
                            key=f"{key}[{i}].index")
        which = range(len(fps)) if e.index is None else [e.index]
        R = None if e.rotate is None else axis_angle_matrix(e.rotate.axis, e.rotate.degrees)
        for j in which:
            fp = fps[j]
            t = np.zeros(3)
            if e.translate is not None:
                t = np.asarray(e.translate, float)
            fp2 = transform_footprint(fp, R=R)
            if e.position is not None:
                t = np.asarray(e.position, float) - fp2.position
            fps[j] = transform_footprint(fp2, t=t)
    return out


def place_on_terrain(footprints: dict, terrain, ground: float, mode: str = "project", align_normal: bool = True,
                     handles=None) -> dict:
    """Move footprints onto a terrain.

    Parameters
    ----------
    footprints : dict of str to list of Footprint
    terrain : Terrain
    ground : float
        Height of the original ground along the terrain's up axis.
    mode : {"project", "place"}
        ``project`` keeps the clearance of the footprint's lowest vertex above
        ``ground``; ``place`` puts that vertex on the surface.
    align_normal : bool
        Rotate each footprint about its centre so its up axis follows the
        terrain normal under it.
    handles : iterable of str, optional
        Only these handles (default all).

    Returns
    -------
    dict of str to list of Footprint
    """
    u = terrain.u
    out = {}
    for name, fps in footprints.items():
        if handles is not None and name not in handles:
            out[name] = list(fps)
            continue
        new = []
        for fp in fps:
            clearance = 0.0 if mode == "place" else max(float((fp.vertices @ u).min()) - ground, 0.0)
            R = rotation_between(u, terrain.normal(fp.position[None])[0]) if align_normal else np.eye(3)
            fp2 = transform_footprint(fp, R=R)
            gap = fp2.vertices @ u - terrain.height(fp2.vertices)
            fp2 = transform_footprint(fp2, t=(clearance - gap.min()) * u)
            new.append(fp2)
        out[name] = new
    return out


def body_offsets(old: dict, new: dict, n_frames: int, sigma: float = 2.0) -> np.ndarray:
    """Per-frame body translation (T, 3): the mean over feet of each foot's footprint displacement.

    Each foot's displacement is constant over a footprint and linear in time
    between footprints (held before the first and after the last); the mean
    over feet is smoothed with a Gaussian of ``sigma`` frames.
    """
    T = int(n_frames)
    tracks = []
    for name, fps in old.items():
        if not fps:
            continue
        times, vals = [], []
        for a, b in zip(fps, new[name]):
            d = b.position - a.position
            times += [a.start, a.end]
            vals += [d, d]
        times = np.asarray(times, float)
        vals = np.asarray(vals)
        f = np.arange(T, dtype=float)
        tracks.append(np.stack([np.interp(f, times, vals[:, j]) for j in range(3)], 1))
    if not tracks:
        return np.zeros((T, 3))
    D = np.mean(tracks, axis=0)
    return gaussian_smooth(D, sigma) if sigma > 0 and T > 2 else D


def body_motion(seq, feet: dict, old: dict, new: dict, sigma: float = 2.0, up: str = "+Y") -> tuple[np.ndarray, np.ndarray]:
    """Per-frame rigid body motion ``x' = R[k] x + t[k]`` that follows the footprint changes.

    Each foot's displacement track is built as in :func:`body_offsets`; the
    body moves by the mean displacement.  With three or more feet it also
    pitches: about the horizontal axis across the feet's long (ground) axis,
    through the body's centre, by the slope of the height changes along that
    axis — so a creature on stairs leans into the climb when its front feet
    stand higher than its hind feet.  It never rolls or yaws (the path, not the
    footprints, turns it).  With fewer feet it only translates.  Translations
    of the body centre and rotation logs are smoothed with a Gaussian of
    ``sigma`` frames.

    Returns
    -------
    R : (T, 3, 3) float64
    t : (T, 3) float64
    """

    T = seq.n_frames
    names = [n for n in old if old[n]]
    f = np.arange(T, dtype=float)
    tracks = {}
    for n in names:
        times, vals = [], []
        for a, b in zip(old[n], new[n]):
            times += [a.start, a.end]
            vals += [b.position - a.position] * 2
        vals = np.asarray(vals)
        tracks[n] = np.stack([np.interp(f, np.asarray(times, float), vals[:, j]) for j in range(3)], 1)
    R = np.tile(np.eye(3), (T, 1, 1))
    D = np.mean([tracks[n] for n in names], axis=0) if names else np.zeros((T, 3))
    t = D.copy()
    if len(names) >= 3:
        u = up_basis(up)[0]
        P = np.stack([seq.vertices[:, feet[n]].mean(1) for n in names], 1)  # (T, k, 3)
        H = np.stack([tracks[n] for n in names], 1) @ u  # (T, k) height changes
        c = seq.vertices.mean(1)
        for k in range(T):
            G = P[k] - (P[k] @ u)[:, None] * u
            m = G.mean(0)
            X = G - m
            axis = np.linalg.svd(X, full_matrices=False)[2][0]  # the feet's long axis (the body's heading)
            a = X @ axis
            var = float(a @ a)
            if var <= 1e-12 * max(float(np.abs(X).max()) ** 2, 1e-300):
                continue
            slope = float(a @ (H[k] - H[k].mean())) / var
            Rk = axis_angle_matrix(np.cross(axis, u), np.degrees(np.arctan(slope)))  # lifts +axis for slope > 0
            pivot = m + float(c[k] @ u) * u  # about the body's centre height: the torso stays, nose and tail tilt
            R[k] = Rk
            t[k] = pivot + D[k] - Rk @ pivot
    if sigma > 0 and T > 2:
        # smooth the motion of the body's centre, not the translation about the origin
        c = seq.vertices.mean(1)
        shift = np.einsum("kij,kj->ki", R, c) + t - c  # how far the body centre moves
        L = quat_log(make_sign_continuous(matrix_to_quat_wxyz(R), axis=0))
        R = log_to_matrix(gaussian_smooth(L, sigma))
        t = c + gaussian_smooth(shift, sigma) - np.einsum("kij,kj->ki", R, c)
    return R, t


def _interp_tracks(T: int, keys: list, vals: np.ndarray, rots: np.ndarray):
    """Piecewise-linear offsets (T, 3) and log-linear relative rotations (T, 3, 3) through keyed frames."""

    f = np.arange(T, dtype=float)
    keys = np.asarray(keys, float)
    off = np.stack([np.interp(f, keys, vals[:, j]) for j in range(3)], 1)
    L = quat_log(make_sign_continuous(matrix_to_quat_wxyz(rots), axis=0))
    Lf = np.stack([np.interp(f, keys, L[:, j]) for j in range(3)], 1)
    return off, log_to_matrix(Lf)


def footprint_targets(seq, handles: dict, footprints: dict, dense: bool = True) -> dict:
    """Keyframe targets: at every frame of every footprint, the foot handle at its planted pose.

    With ``dense`` every frame becomes a keyframe for every foot: between two
    footprints a foot's correction (planted pose minus its pose in ``seq``)
    is interpolated in time — offsets linearly, rotations through quaternion
    logs — so a swinging foot moves smoothly from one footprint to the next
    instead of snapping (and is not held where the input had it, which is what
    the Editor does with handles a keyframe leaves out).

    Returns
    -------
    dict of int to dict of str to (position (3,), rotation (3, 3))
        The rotation is relative to the handle in ``seq`` at that frame.
    """
    T = seq.n_frames
    targets: dict = {}
    for name, fps in footprints.items():
        if not fps:
            continue
        ids = np.asarray(handles[name], np.int64)
        keys, offs, rots = [], [], []
        for fp in fps:
            for k in fp.frames:
                H = seq.vertices[k, ids]
                if len(ids) >= 3:
                    _, R, _ = similarity_fit(H, fp.vertices, scale=False)
                else:
                    R = np.eye(3)
                targets.setdefault(k, {})[name] = (fp.position.copy(), R)
                keys.append(k)
                offs.append(fp.position - H.mean(0))
                rots.append(R)
        if dense:
            off, Rr = _interp_tracks(T, keys, np.asarray(offs), np.asarray(rots))
            c = seq.vertices[:, ids].mean(1)
            planted = set(keys)
            for k in range(T):
                if k not in planted:
                    targets.setdefault(k, {})[name] = (c[k] + off[k], Rr[k])
    return targets


def keyed_targets(seq, handles: dict, keyed: dict) -> dict:
    """Spread sparse per-handle keyframe targets to every frame (offsets linear, rotations log-linear).

    ``keyed``: ``{frame: {name: (position, rotation or None)}}`` on ``seq``;
    before the first / after the last key a handle's correction is held.
    """
    T = seq.n_frames
    per: dict = {}
    for f, d in keyed.items():
        for name, (p, R) in d.items():
            per.setdefault(name, []).append((int(f), np.asarray(p, float), np.eye(3) if R is None else R))
    out: dict = {}
    for name, items in per.items():
        items.sort(key=lambda x: x[0])
        ids = np.asarray(handles[name], np.int64)
        c = seq.vertices[:, ids].mean(1)
        keys = [f for f, _, _ in items]
        offs = np.array([p - c[f] for f, p, _ in items])
        rots = np.array([R for _, _, R in items])
        off, Rr = _interp_tracks(T, keys, offs, rots)
        for k in range(T):
            out.setdefault(k, {})[name] = (c[k] + off[k], Rr[k])
    return out


def plant(seq, handles: dict, footprints: dict, options=None, extra_targets=None, progress=None):
    """Solve the sequence with every footprint frame as a keyframe (the feet stay planted).

    Parameters
    ----------
    seq : MeshSequence
    handles : dict of str to (k,) int
        At least the foot handles.
    footprints : dict of str to list of Footprint
    options : dict, optional
        Editor options.
    extra_targets : dict, optional
        Sparse keyframe targets of other handles, same layout as
        :func:`footprint_targets`; spread to every frame by :func:`keyed_targets`
        (footprints win on a clash).

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """

    targets = {}
    for f, d in keyed_targets(seq, handles, extra_targets or {}).items():
        targets.setdefault(f, {}).update(d)
    for f, d in footprint_targets(seq, handles, footprints).items():
        targets.setdefault(f, {}).update(d)
    used = {n: handles[n] for d in targets.values() for n in d}
    # keyframes where a footprint begins and ends (paper §4.1: footprint frames are keyframes; the
    # frames inside a footprint and between footprints are propagated with the feet at their targets)
    must = [f for fps in footprints.values() for fp in fps for f in (fp.start, fp.end)]
    return solve_targets(seq, used, targets, options, progress=progress, must=must)


def foot_skate(seq, ids, fp: Footprint) -> float:
    """Largest distance of the handle centroid from its mean over a footprint (0 = perfectly planted)."""
    c, _ = handle_trajectory(seq.vertices[fp.start:fp.end + 1], ids)
    return float(np.linalg.norm(c - c.mean(0), axis=1).max())
