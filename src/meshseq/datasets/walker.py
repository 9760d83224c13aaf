"""A skinned legged creature walking along +X with genuinely planted feet.

The rest shape (:mod:`._creature`) is one closed, manifold surface: torso,
tail, neck and head swept along a spine, with 2, 4 or 6 legs grown out of
holes in the torso grid, each ending in a foot with a flat sole on y = 0.

Animation: a root bone moves forward at ``speed`` with a small bob and pitch;
the tail sways and the head nods; every leg is a hip -> knee -> ankle chain
solved each frame by analytic two-bone IK from the hip to the ankle target of
the gait.  A foot in stance keeps exactly the same transform (no rotation, the
same translation, computed from the step index only), and its sole vertices
are skinned 100 % to the foot bone, so they are bit-for-bit stationary and lie
exactly on y = 0.  In swing the foot lifts by up to ``lift``, pitches (heel
off, toe up before landing) and moves forward by one ``stride``.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import UsageError
from ..core.sequence import MeshSequence
from ._creature import LAYOUTS, creature
from ._params import check_float, check_int

__all__ = ["walker", "walker_stance", "walker_leg_names"]

#: phase offset of the whole gait at frame 0 (so no foot starts exactly at a phase boundary)
_PHASE0 = 0.1
#: IK keeps the hip-ankle distance below this fraction of the leg length
_REACH = 0.97
#: the body may crouch by at most this fraction of the hip height to reach a long stride
_CROUCH = 0.45
#: peak foot pitch in swing (radians), lowered for small lifts
_PITCH = 0.35


def walker_leg_names(legs: int = 4) -> list[str]:
    """Names of the feet for a leg count: ``l, r`` (2); ``fl, fr, hl, hr`` (4); ``l1, r1, l2, r2, l3, r3`` (6).

    The groups of :func:`walker` are these names prefixed with ``foot_``.
    """
    legs = check_int("walker", "legs", legs, choices=(2, 4, 6))
    return [leg[0] for leg in LAYOUTS[legs]["legs"]]


def _check(frames, speed, stride, legs, fps, resolution, lift, bob):
    f = "walker"
    frames = check_int(f, "frames", frames, lo=1)
    speed = check_float(f, "speed", speed, lo=0.0, hi=20.0, lo_open=True)
    stride = check_float(f, "stride", stride, lo=0.0, hi=5.0, lo_open=True)
    legs = check_int(f, "legs", legs, choices=(2, 4, 6))
    fps = check_float(f, "fps", fps, lo=0.0, lo_open=True)
    resolution = check_float(f, "resolution", resolution, lo=0.5, hi=4.0)
    lift = check_float(f, "lift", lift, lo=0.0, hi=0.5)
    bob = check_float(f, "bob", bob, lo=0.0, hi=0.2)
    cycle_frames = stride / speed * fps
    if cycle_frames < 6:
        raise UsageError(
            f"walker: speed/stride: a gait cycle of stride/speed*fps = {cycle_frames:.3g} frames is too short "
            "(expected >= 6 frames; lower speed or raise stride)"
        )
    return frames, speed, stride, legs, fps, resolution, lift, bob


def _gait(frames, fps, speed, stride, duty, phase):
    """Foot offsets from the rest ankle for one leg.

    Returns ``stance (T,) bool``, ``dx (T,)``, ``s (T,)`` the swing parameter
    in [0, 1] (0 in stance).
    """
    period = stride / speed
    tau = np.arange(frames) / fps
    q = tau / period + phase + _PHASE0
    k = np.floor(q)
    frac = q - k
    stance = frac < duty
    # planted under the hip's position at mid-stance; depends on the step index only
    base = stride * (k - phase - _PHASE0 + duty / 2)
    s = np.where(stance, 0.0, np.clip((frac - duty) / (1 - duty), 0.0, 1.0))
    ease = 0.5 - 0.5 * np.cos(np.pi * s)
    dx = np.where(stance, base, base + stride * ease)
    return stance, dx, s


def _runs(mask) -> list[tuple[int, int]]:
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def walker_stance(
    frames: int = 160,
    speed: float = 0.6,
    stride: float = 0.8,
    legs: int = 4,
    fps: float = 30.0,
    resolution: float = 1.0,
    lift: float = 0.1,
    bob: float = 0.015,
) -> dict[str, list[tuple[int, int]]]:
    """Stance intervals of every foot of :func:`walker` with the same arguments.

    Takes exactly :func:`walker`'s arguments (those that do not change the
    gait are accepted and ignored), so ``walker_stance(**params)`` matches
    ``walker(**params)``.

    Returns
    -------
    dict of str to list of (int, int)
        ``{"foot_fl": [(start, end), ...], ...}``: inclusive frame ranges in
        which that foot's sole is planted (stationary, on y = 0).  Intervals
        touching frame 0 or the last frame are clipped to the sequence.

    Examples
    --------
    >>> st = walker_stance(frames=40)
    >>> sorted(st)
    ['foot_fl', 'foot_fr', 'foot_hl', 'foot_hr']
    >>> st["foot_hl"][0]
    (0, 23)
    """
    frames, speed, stride, legs, fps, *_ = _check(frames, speed, stride, legs, fps, resolution, lift, bob)
    lay = LAYOUTS[legs]
    out = {}
    for name, _, _, phase, _ in lay["legs"]:
        stance, _, _ = _gait(frames, fps, speed, stride, lay["duty"], phase)
        out[f"foot_{name}"] = _runs(stance)
    return out


# -- small rigid-transform helpers (R (T,3,3), t (T,3); x -> R x + t) ------------------------------
def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(np.shape(a) + (3, 3))
    R[..., 0, 0], R[..., 0, 2], R[..., 2, 0], R[..., 2, 2], R[..., 1, 1] = c, s, -s, c, 1.0
    return R


def _about(R, J):
    """Rotation ``R`` about the rest point ``J``: ``x -> R (x - J) + J``."""
    return R, J - np.einsum("tij,j->ti", R, J)


def _compose(A, B):
    """``A o B`` (apply B first)."""
    RA, tA = A
    RB, tB = B
    return np.einsum("tij,tjk->tik", RA, RB), np.einsum("tij,tj->ti", RA, tB) + tA


def _apply(X, p):
    R, t = X
    return np.einsum("tij,j->ti", R, p) + t


def _too_long(stride, legs, cr, duty) -> str:
    """The message for a stride the legs cannot reach, with a rough upper bound.

    With the deepest crouch allowed (_CROUCH of the hip height) a planted foot may be
    ``duty * stride / 2`` ahead of or behind the hip, within _REACH of the leg length.
    """
    leg = cr.legs[0]
    reach = _REACH * (np.linalg.norm(leg.knee - leg.hip) + np.linalg.norm(leg.ankle - leg.knee))
    h = (1 - _CROUCH) * (leg.hip[1] - leg.ankle[1])
    bound = 2 * np.sqrt(max(reach**2 - h**2, 0.0)) / duty
    return (
        f"walker: stride: {stride:g} is too long for the legs of the {legs}-legged walker "
        f"(expected a stride below about {0.9 * bound:.2g})"
    )


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def walker(
    frames: int = 160,
    speed: float = 0.6,
    stride: float = 0.8,
    legs: int = 4,
    fps: float = 30.0,
    resolution: float = 1.0,
    lift: float = 0.1,
    bob: float = 0.015,
) -> MeshSequence:
    """A legged creature walking in a straight line along +X on the ground y = 0 (+Y up).

    Parameters
    ----------
    frames : int
        Number of frames (default 160: four gait cycles of 40 frames at the default gait).
    speed : float
        Forward speed of the body, in length units per second (the creature
        is about 3.6 long and 1.9 high; hips at about 0.95).
    stride : float
        Distance the body advances per gait cycle, i.e. how far each foot
        moves in one swing.  The cycle lasts ``stride / speed`` seconds.  If
        the legs cannot reach that far, the body crouches; if even a deep
        crouch cannot reach, :class:`UsageError`.
    legs : {2, 4, 6}
        A biped (feet ``l, r``; alternating steps), a quadruped (``fl, fr,
        hl, hr``; lateral-sequence walk, three feet down) or a hexapod
        (``l1, r1, l2, r2, l3, r3`` front to back; alternating tripods).
    fps : float
        Frames per second.
    resolution : float in [0.5, 4]
        Mesh density; vertex and face counts grow as ``resolution**2``.
        1.0 gives about 6.8k vertices / 13.5k triangles (4 legs);
        1.5 gives about 14.7k vertices / 29.4k triangles (the paper's horse scale; use it with
        ``frames=420`` for benchmarks).  See docs/datasets.md for a table.
    lift : float
        Peak height of a foot above the ground in swing.
    bob : float
        Amplitude of the body's vertical bob (twice per cycle).

    Returns
    -------
    MeshSequence
        One closed, manifold, outward-oriented component.  ``groups``:
        ``foot_<name>`` (each foot's flat sole, rigid with the foot bone, on
        y = 0 and stationary in world space during stance; see
        :func:`walker_stance`), ``head``, ``tail`` (the outer half of the
        tail) and ``body`` (three rings of the torso around its middle, pure
        root bone; their centroid follows the body's path).

    Raises
    ------
    UsageError
        A bad argument (named in the message).

    Examples
    --------
    >>> seq = walker(frames=10, resolution=0.5)
    >>> seq.n_frames, sorted(seq.groups)[:2]
    (10, ['body', 'foot_fl'])
    """
    frames, speed, stride, legs, fps, resolution, lift, bob = _check(
        frames, speed, stride, legs, fps, resolution, lift, bob
    )
    cr, X = _rig(frames, speed, stride, legs, fps, resolution, lift, bob)
    Vs = skin(cr, X, 0, frames)
    groups = {k: v.copy() for k, v in cr.groups.items()}
    return MeshSequence(Vs, cr.F.copy(), fps=fps, name="walker", groups=groups)


def _rig(frames, speed, stride, legs, fps, resolution, lift, bob):
    """The creature and every bone's world transform per frame: ``(creature, {bone: (R (T,3,3), t (T,3))})``.

    Small for any length (a dozen floats per bone and frame); :func:`skin` makes positions from it
    for any range of frames, which is how a long walker is streamed (:mod:`meshseq.datasets.streamed`).
    """
    cr = creature(legs, round(resolution, 6))
    V = cr.V
    duty = cr.duty
    period = stride / speed
    tau = np.arange(frames) / fps
    wt = 2 * np.pi * tau / period

    # -- gait of every leg -------------------------------------------------------------
    gaits = []
    for leg in cr.legs:
        stance, dx, s = _gait(frames, fps, speed, stride, duty, leg.phase)
        A = np.tile(leg.ankle, (frames, 1))
        A[:, 0] = leg.ankle[0] + dx
        A[:, 1] = leg.ankle[1] + np.where(stance, 0.0, lift * np.sin(np.pi * s) ** 2)
        # toe/heel pitch, small enough that the lifting foot never dips below the ground:
        # near lift-off the rise is ~ pi^2 lift s^2 and the toe drops ~ 2 pi^2 pitch reach s^2
        pitch_max = min(_PITCH, 0.9 * lift / (2 * leg.reach))
        pitch = np.where(stance, 0.0, -pitch_max * np.sin(2 * np.pi * s) * np.sin(np.pi * s))
        gaits.append((stance, A, pitch))

    # -- root: forward motion, bob, pitch; crouch so that every leg can reach -----------
    c_root = cr.joints["root"]
    R_root = _rot_z(0.012 * np.sin(wt + 0.3))
    bob_y = bob * np.cos(2 * wt)
    t_fwd = np.zeros((frames, 3))
    t_fwd[:, 0] = speed * tau
    t_fwd[:, 1] = bob_y
    crouch = 0.0
    for leg, (stance, A, _) in zip(cr.legs, gaits):
        L1 = np.linalg.norm(leg.knee - leg.hip)
        L2 = np.linalg.norm(leg.ankle - leg.knee)
        H0 = np.einsum("tij,j->ti", R_root, leg.hip - c_root) + c_root + t_fwd
        D = A - H0
        dxz2 = D[:, 0] ** 2 + D[:, 2] ** 2
        lim2 = (_REACH * (L1 + L2)) ** 2
        if np.any(dxz2 >= lim2):
            raise UsageError(_too_long(stride, legs, cr, duty))
        need = np.max(H0[:, 1] - A[:, 1] - np.sqrt(lim2 - dxz2))
        crouch = max(crouch, float(need))
    leg_height = cr.legs[0].hip[1] - cr.legs[0].ankle[1]
    if crouch > _CROUCH * leg_height:
        raise UsageError(_too_long(stride, legs, cr, duty))
    t_root = t_fwd.copy()
    t_root[:, 1] -= crouch
    root = (R_root, c_root + t_root - np.einsum("tij,j->ti", R_root, c_root))

    # -- spine chain: tail sway, head nod ------------------------------------------------------
    X = {"root": root}
    parent = root
    for k, name in enumerate(("tail1", "tail2", "tail3")):
        yaw = (0.10 + 0.05 * k) * np.sin(wt - 0.7 * k)
        lift_t = _rot_z(0.04 * np.sin(2 * wt - 0.5 * k))
        parent = _compose(parent, _about(np.einsum("tij,tjk->tik", _rot_y(yaw), lift_t), cr.joints[name]))
        X[name] = parent
    nod = 0.04 * np.sin(2 * wt + 0.8)
    X["neck"] = _compose(root, _about(_rot_z(nod), cr.joints["neck"]))
    X["head"] = _compose(X["neck"], _about(np.einsum("tij,tjk->tik", _rot_z(-0.7 * nod), _rot_y(0.06 * np.sin(wt))),
                                           cr.joints["head"]))

    # -- legs: two-bone IK from the hip to the ankle target --------------------------------------
    for leg, (stance, A, pitch) in zip(cr.legs, gaits):
        L1 = np.linalg.norm(leg.knee - leg.hip)
        L2 = np.linalg.norm(leg.ankle - leg.knee)
        H = _apply(root, leg.hip)
        D = A - H
        d = np.linalg.norm(D, axis=1)
        u = D / d[:, None]
        p = np.einsum("tij,j->ti", R_root, leg.bend)
        w = _unit(p - np.einsum("ti,ti->t", p, u)[:, None] * u)
        a = (L1**2 - L2**2 + d**2) / (2 * d)
        b = np.sqrt(np.maximum(L1**2 - a**2, 0.0))
        K = H + a[:, None] * u + b[:, None] * w
        n_w = np.cross(u, w)
        u_r = _unit(leg.ankle - leg.hip)
        n_r = np.cross(u_r, leg.bend)

        def frame(d_, n_):
            return np.stack([d_, n_, np.cross(d_, n_)], axis=-1)

        for (j0, j1, w0, w1), bone in zip(((leg.hip, leg.knee, H, K), (leg.knee, leg.ankle, K, A)), leg.bones[:2]):
            Fr = frame((j1 - j0) / np.linalg.norm(j1 - j0), n_r)
            Fw = frame(_unit(w1 - w0), n_w)
            R = np.einsum("tij,kj->tik", Fw, Fr)
            X[cr.bones[bone]] = (R, w0 - np.einsum("tij,j->ti", R, j0))
        R_ft = _rot_z(pitch)
        X[cr.bones[leg.bones[2]]] = (R_ft, A - np.einsum("tij,j->ti", R_ft, leg.ankle))

    return cr, X


def skin(cr, X, a: int, b: int) -> np.ndarray:
    """Linear blend skinning of frames ``a`` to ``b`` (exclusive): ``(b - a, n, 3)`` float64."""
    V, W = cr.V, cr.W
    Vs = np.zeros((b - a, V.shape[0], 3))
    for k, name in enumerate(cr.bones):
        idx = np.flatnonzero(W[:, k])
        if idx.size == 0:
            continue
        R, t = X[name]
        P = np.einsum("tij,kj->tki", R[a:b], V[idx]) + t[a:b, None, :]
        Vs[:, idx] += W[idx, k][None, :, None] * P
    return Vs
