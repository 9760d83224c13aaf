"""Deformation filtering (paper §4.4): filter handle trajectories in a hierarchy, then solve.

The hierarchy's root is the mesh centroid with its best-fit rotation (all
vertices, relative to frame 0).  Every handle's parent is the root unless a
``parents`` entry names another handle.  Each handle's trajectory (centroid and
rotation) is expressed in its parent's local frame; the root's world trajectory
and all relative trajectories are filtered (cartoon ``X − s · X ⊗ LoG`` or
Gaussian; the ends padded by point reflection, so a motion at constant speed
passes unchanged), then composed back to world space from the root down.  Footprints
of the ``feet`` handles are never filtered: inside a footprint the foot keeps
its original planted pose, blended back into the filtered motion over
``blend_frames`` frames on each side so nothing jumps.  Every frame becomes a
keyframe with every handle at its filtered pose.

Examples
--------
>>> import numpy as np
>>> from meshseq.advanced.filtering import hierarchy_order
>>> hierarchy_order(["a", "b", "c"], {"c": "b"})
['a', 'b', 'c']
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SpecError
from ..footprints.detect import detect_all, handle_trajectory
from ..signal import cartoon_filter, filter_rotations, gaussian_smooth
from ..transforms import project_rotation
from .._solve import solve_targets

__all__ = ["root_trajectory", "hierarchy_order", "to_parent_frames", "to_world", "filter_trajectories",
           "keep_spread_of", "filter_sequence"]


def root_trajectory(Vs) -> tuple[np.ndarray, np.ndarray]:
    """Mesh centroid (T, 3) and best-fit rotation (T, 3, 3) of all vertices relative to frame 0."""
    Vs = np.asarray(Vs, float)
    return handle_trajectory(Vs, np.arange(Vs.shape[1]))


def hierarchy_order(names, parents: dict, key: str = "filter.parents") -> list[str]:
    """Handles ordered parents first; raises on unknown names or cycles."""
    names = list(names)
    for child, par in parents.items():
        if child not in names:
            raise SpecError(f"unknown handle {child!r} (expected one of: {', '.join(names)})", key=f"{key}.{child}")
        if par not in names:
            raise SpecError(f"unknown parent handle {par!r} (expected one of: {', '.join(names)})",
                            key=f"{key}.{child}")
    order, state = [], {}

    def visit(n, chain):
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            raise SpecError(f"the hierarchy has a cycle: {' -> '.join(chain + [n])}", key=key)
        state[n] = 1
        if n in parents:
            visit(parents[n], chain + [n])
        state[n] = 2
        order.append(n)

    for n in names:
        visit(n, [])
    return order


def to_parent_frames(traj: dict, root, parents: dict, order) -> dict:
    """World trajectories ``{name: (c (T,3), R (T,3,3))}`` to parent-local ones (root stays world)."""
    out = {}
    for n in order:
        pc, pR = traj[parents[n]] if n in parents else root
        c, R = traj[n]
        out[n] = (np.einsum("tji,tj->ti", pR, c - pc), np.einsum("tji,tjk->tik", pR, R))
    return out


def to_world(local: dict, root, parents: dict, order) -> dict:
    """Inverse of :func:`to_parent_frames`, composing from the root down."""
    out = {}
    for n in order:
        pc, pR = out[parents[n]] if n in parents else root
        c, R = local[n]
        out[n] = (pc + np.einsum("tij,tj->ti", pR, c), np.einsum("tij,tjk->tik", pR, R))
    return out


def _filter_fn(kind: str, sigma: float, strength: float):
    # odd (point-reflection) end padding: a handle still moving at the first or last frame keeps its
    # speed there (mirror padding stopped it: the cow's Gaussian spread the handles 13 % at frame 0)
    if kind == "cartoon":
        return lambda X: cartoon_filter(X, sigma, strength, pad="odd")
    if kind == "gaussian":
        return lambda X: gaussian_smooth(X, sigma, strength, pad="odd")
    raise SpecError(f"expected 'cartoon' or 'gaussian', got {kind!r}", key="filter.kind")


def filter_trajectories(traj: dict, root, parents: dict, kind="cartoon", sigma=3.0, strength=1.0,
                        filter_root=True, filter_rotations_too=True) -> dict:
    """Filter a handle hierarchy's trajectories; returns filtered world trajectories."""
    order = hierarchy_order(list(traj), parents)
    f = _filter_fn(kind, sigma, strength)
    if strength == 0:
        return {n: (c.copy(), R.copy()) for n, (c, R) in traj.items()}
    local = to_parent_frames(traj, root, parents, order)
    rc, rR = root
    if filter_root:
        rc = f(rc)
        rR = filter_rotations(rR, f) if filter_rotations_too else rR
    flocal = {}
    for n, (c, R) in local.items():
        flocal[n] = (f(c), filter_rotations(R, f) if filter_rotations_too else R)
    return to_world(flocal, (rc, rR), parents, order)


def _spread(P: np.ndarray) -> np.ndarray:
    """``(T,)`` RMS distance of the points ``P (T, k, 3)`` from their centroid at each frame."""
    return np.sqrt(((P - P.mean(1, keepdims=True)) ** 2).sum(-1).mean(1))


def keep_spread_of(traj: dict, filt: dict) -> dict:
    """``filt`` with each frame's handle centroids scaled about their common centroid so that their
    spread (RMS distance from it) is ``traj``'s at that frame; rotations unchanged.

    Why (the Gaussian's default): every frame is solved with the input frame as its rest shape, so a
    smoothed spread can only be met by stretching or squeezing the body at a constant cross-section.
    On the elastic cow (its legs stretch up to 3.6× while it bounces) the Gaussian at σ = 3 spread the
    handles by up to 25 % and the volume followed: 0.95 – 1.08 of the input's.  Keeping the spread
    still smooths where the handles are and how they turn, not how far apart they are.
    """
    names = list(filt)
    if len(names) < 2:
        return filt
    P0 = np.stack([traj[n][0] for n in names], 1)
    P1 = np.stack([filt[n][0] for n in names], 1)
    s1 = _spread(P1)
    f = np.divide(_spread(P0), s1, out=np.ones_like(s1), where=s1 > 0)
    m = P1.mean(1, keepdims=True)
    P = m + (P1 - m) * f[:, None, None]
    return {n: (P[:, i], filt[n][1]) for i, n in enumerate(names)}


def _footprint_weights(T: int, fps, blend: int) -> np.ndarray:
    w = np.zeros(T)
    for fp in fps:
        w[fp.start:fp.end + 1] = 1.0
        for d in range(1, blend + 1):
            v = 1.0 - d / (blend + 1)
            for k in (fp.start - d, fp.end + d):
                if 0 <= k < T:
                    w[k] = max(w[k], v)
    return w


def filter_sequence(seq, handles: dict, *, kind: str = "cartoon", sigma: float = 3.0, strength: float = 1.0,
                    parents: dict | None = None, feet=(), detect=None, filter_root: bool = True,
                    filter_rotations: bool = True, blend_frames: int = 3, keep_spread: bool | None = None,
                    options=None, progress=None):
    """Deformation filtering end to end.

    Parameters
    ----------
    seq : MeshSequence
    handles : dict of str to (k,) int
        The handles of the hierarchy (all are constrained at every frame).
    kind : {"cartoon", "gaussian"}
    sigma : float
        Filter width in frames.
    strength : float
        0 gives the input back.
    parents : dict of str to str, optional
    feet : iterable of str
        Handles whose footprints are kept unfiltered.
    detect : dict, optional
        Footprint detection parameters.
    keep_spread : bool, optional
        Keep each frame's spread of the handles at the input's (:func:`keep_spread_of`).  Default:
        on for ``gaussian`` (smoothing), off for ``cartoon`` (its overshoot includes squash and stretch).
    options : EditorOptions or dict, optional
        Editor options.

    Every argument after ``handles`` is keyword-only.

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """
    parents = dict(parents or {})
    if not handles:
        raise SpecError("expected at least one handle to filter", key="filter.handles")
    for n in feet:
        if n not in handles:
            raise SpecError(f"unknown foot handle {n!r} (expected one of: {', '.join(handles)})", key="filter.feet")
    Vs = seq.vertices
    T = seq.n_frames
    traj = {n: handle_trajectory(Vs, ids) for n, ids in handles.items()}
    root = root_trajectory(Vs)
    filt = filter_trajectories(traj, root, parents, kind, sigma, strength, filter_root, filter_rotations)
    if keep_spread is None:
        keep_spread = kind == "gaussian"
    if keep_spread and strength != 0:
        filt = keep_spread_of(traj, filt)
    fps = detect_all(seq, {n: handles[n] for n in feet}, **(detect or {})) if feet else {}
    for n, lst in fps.items():
        if not lst:
            continue
        w = _footprint_weights(T, lst, blend_frames)
        c0, R0 = traj[n]
        # inside a footprint: the planted pose (constant), not the per-frame original
        cp, Rp = c0.copy(), R0.copy()
        for fp in lst:
            cp[fp.start:fp.end + 1] = fp.position
            Rp[fp.start:fp.end + 1] = fp.rotation
        cf, Rf = filt[n]
        c = w[:, None] * cp + (1 - w[:, None]) * cf
        R = project_rotation(w[:, None, None] * Rp + (1 - w[:, None, None]) * Rf)
        filt[n] = (c, R)
    targets = {}
    for k in range(T):
        d = {}
        for n, ids in handles.items():
            c, R = filt[n]
            # rotation relative to the input at frame k: R_new(k) R_orig(k)^T
            d[n] = (c[k], R[k] @ traj[n][1][k].T)
        targets[k] = d
    must = [f for lst in fps.values() for fp in lst for f in (fp.start, fp.end)]
    out, report = solve_targets(seq, handles, targets, options, progress=progress, must=must)
    report["filter"] = {
        "kind": kind, "sigma": sigma, "strength": strength, "handles": list(handles), "keep_spread": bool(keep_spread),
        "parents": parents, "unfiltered_footprints": {n: len(v) for n, v in fps.items()},
        "max_target_shift": float(max(np.linalg.norm(filt[n][0] - traj[n][0], axis=1).max() for n in handles)),
    }
    return out, report
