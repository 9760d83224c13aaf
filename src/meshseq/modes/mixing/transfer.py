"""Handle-based deformation mixing (paper §4.3).

The target sequence keeps its small-scale deformation while pairs of its
handles follow the large-scale motion of corresponding handles on a source
sequence.  For each pair the source handle's centroid trajectory is aligned to
the target handle's own trajectory by a similarity transform (Umeyama: scale,
rotation, translation) — or a rigid one, or none — and the target handle is
constrained, at every frame, to the aligned position and to the source
handle's rotation (conjugated by the alignment rotation, relative to frame 0).
The ``rest`` alignment anchors the source instead of fitting it: the target handle
starts where it is at frame 0 and moves by the source handle's displacement and
rotation since the source's frame 0 (same axes and units).  A trajectory fit only
makes sense for a source doing the same kind of motion (a slowed gallop onto a
gallop); between different motions it is arbitrary — the collapsing horse's falling
head fitted rigidly onto the gallop's head loop came out turned by 173°, so the head
*rose* by 0.7 (a quarter of the horse's diagonal) while the hooves were held.
A source of another length is resampled in time (positions linearly,
rotations by normalized linear blending) onto the target's frames.

When a source trajectory barely moves (its spread is below 1e-6 of the
target's diagonal) the rotation and scale of a fit are undetermined; that pair
is aligned by translation only.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SpecError
from ..footprints.detect import handle_trajectory
from ..transforms import project_rotation, similarity_fit
from .._solve import solve_targets

__all__ = ["resample_trajectory", "align_trajectory", "mixing_targets", "mix"]


def resample_trajectory(c, R, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Resample a trajectory ``c`` (S, 3), ``R`` (S, 3, 3) uniformly in time onto ``n_frames`` frames."""
    S = len(c)
    if S == n_frames:
        return c.copy(), R.copy()
    x = np.linspace(0, S - 1, n_frames)
    i0 = np.clip(np.floor(x).astype(int), 0, S - 1)
    i1 = np.minimum(i0 + 1, S - 1)
    a = (x - i0)
    cn = (1 - a)[:, None] * c[i0] + a[:, None] * c[i1]
    Rn = project_rotation((1 - a)[:, None, None] * R[i0] + a[:, None, None] * R[i1])
    return cn, Rn


ALIGNS = ("similarity", "rigid", "rest", "none")


def align_trajectory(src, dst, mode: str = "similarity", tol: float = 1e-6) -> tuple[float, np.ndarray, np.ndarray]:
    """Transform ``(s, R, t)`` with ``dst ≈ s R src + t`` for trajectories (T, 3).

    ``similarity`` / ``rigid``: the least-squares fit over the whole trajectories; ``rest``: no
    rotation or scale, the source's frame 0 put on the target's frame 0 (``t = dst[0] − src[0]``);
    ``none``: the identity.
    """
    if mode not in ALIGNS:
        raise SpecError(f"expected one of {', '.join(map(repr, ALIGNS))}, got {mode!r}", key="mixing.align")
    if mode == "none":
        return 1.0, np.eye(3), np.zeros(3)
    if mode == "rest":
        return 1.0, np.eye(3), np.asarray(dst[0], float) - np.asarray(src[0], float)
    spread = np.linalg.norm(src - src.mean(0), axis=1).max()
    scale_ref = max(np.linalg.norm(dst - dst.mean(0), axis=1).max(), np.abs(dst).max(), 1.0)
    sv = np.linalg.svd(src - src.mean(0), compute_uv=False)
    if spread < tol * scale_ref or sv[1] < tol * max(sv[0], 1e-300):
        # degenerate (still or collinear): translation only
        return 1.0, np.eye(3), dst.mean(0) - src.mean(0)
    return similarity_fit(src, dst, scale=(mode == "similarity"))


def mixing_targets(target_traj: dict, source_traj: dict, pairs, mode="similarity", rotations=True):
    """Per-frame targets for the target handles and the alignments used.

    Parameters
    ----------
    target_traj : dict name -> (c (T,3), R (T,3,3))
    source_traj : dict name -> (c (T,3), R (T,3,3)), already resampled
    pairs : list of (source_name, target_name)

    Returns
    -------
    targets : dict frame -> dict name -> (position, rotation relative to the target at that frame)
    aligned : dict target_name -> (T, 3) aligned source positions
    fits : dict target_name -> {"scale", "rotation", "translation"}
    """
    targets, aligned, fits = {}, {}, {}
    for sname, tname in pairs:
        cs, Rs = source_traj[sname]
        ct, Rt = target_traj[tname]
        s, R, t = align_trajectory(cs, ct, mode)
        p = s * cs @ R.T + t
        aligned[tname] = p
        fits[tname] = {"scale": float(s), "rotation": R.tolist(), "translation": t.tolist(),
                       "rms_fit": float(np.sqrt(((p - ct) ** 2).sum(1).mean()))}
        if rotations:
            Rw = np.einsum("ij,tjk,lk->til", R, Rs, R)  # source rotation seen in the target's space
            Rrel = np.einsum("tij,tkj->tik", Rw, Rt)  # relative to the target at each frame
        for k in range(len(ct)):
            targets.setdefault(k, {})[tname] = (p[k], Rrel[k] if rotations else None)
    return targets, aligned, fits


def mix(target, target_handles: dict, source, source_handles: dict, pairs, align: str = "similarity",
        rotations: bool = True, hold=(), options=None, progress=None):
    """Deformation mixing end to end.

    Parameters
    ----------
    target : MeshSequence
        The sequence edited (its details are kept).
    target_handles : dict of str to (k,) int
    source : MeshSequence
        The sequence whose handle motion is imposed.
    source_handles : dict of str to (k,) int
    pairs : list of (source_name, target_name)
    align : {"similarity", "rigid", "rest", "none"}
        ``rest`` for a source doing another kind of motion (see the module docstring).
    rotations : bool
        Impose the source handles' rotations too (else solved).
    hold : iterable of str
        Target handles kept where the target has them at every frame.
    options : dict, optional
        Editor options.

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """

    for i, (sn, tn) in enumerate(pairs):
        if tn not in target_handles:
            raise SpecError(f"unknown handle {tn!r} (expected one of: {', '.join(target_handles)})",
                            key=f"mixing.pairs[{i}].target")
        if sn not in source_handles:
            raise SpecError(f"unknown source handle {sn!r}", key=f"mixing.pairs[{i}].source")
    T = target.n_frames
    ttraj = {tn: handle_trajectory(target.vertices, target_handles[tn]) for _, tn in pairs}
    straj = {sn: resample_trajectory(*handle_trajectory(source.vertices, source_handles[sn]), T)
             for sn, _ in pairs}
    targets, aligned, fits = mixing_targets(ttraj, straj, pairs, align, rotations)
    used = {tn: target_handles[tn] for _, tn in pairs}
    for i, n in enumerate(hold):
        if n not in target_handles:
            raise SpecError(f"unknown handle {n!r} (expected one of: {', '.join(target_handles)})",
                            key=f"mixing.hold[{i}]")
        if n in used:
            raise SpecError(f"handle {n!r} is already driven by a pair; it cannot also be held", key=f"mixing.hold[{i}]")
        c = target.vertices[:, target_handles[n]].mean(1)
        for k in range(T):
            targets[k][n] = (c[k], np.eye(3))
        used[n] = target_handles[n]
    out, report = solve_targets(target, used, targets, options, progress=progress)
    report["mixing"] = {"pairs": [list(p) for p in pairs], "align": align, "fits": fits,
                        "source_frames": source.n_frames, "target_frames": T}
    return out, report
