"""Rest shape of the built-in walker: one closed, manifold, outward-oriented surface with skin weights.

The torso is a generalized cylinder swept along a spine curve in the xy-plane
(tail tip to nose, closed at both ends by a single tip vertex).  Each leg
starts at a rectangular hole cut out of the torso's quad grid: the hole's
boundary loop is the leg tube's first ring, so the union is one surface by
construction (no boolean, no stitching tolerance).  The tube follows a smooth
path hip -> knee -> ankle, then flares into a foot whose flat sole lies on
y = 0 and is closed by concentric rings and a centre vertex.

Skin weights come from the parametrization, not from distances: along the
spine (tail bones, root, neck, head) and along each leg (root, thigh, shin,
foot) as differences of smoothsteps, so they sum to one exactly and the foot
and sole vertices are 100 % on the foot bone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from ._params import smoothstep

__all__ = ["LAYOUTS", "Creature", "Leg", "creature"]

#: spine keys: x, y, vertical and lateral semi-axes of the cross-section
_SPINE = np.array(
    [
        [-1.80, 1.00, 0.02, 0.02],  # tail tip
        [-1.52, 1.10, 0.05, 0.05],
        [-1.20, 1.24, 0.085, 0.085],  # tail base
        [-0.98, 1.31, 0.25, 0.22],  # rump
        [-0.60, 1.33, 0.37, 0.32],
        [0.00, 1.29, 0.40, 0.34],  # belly
        [0.50, 1.33, 0.37, 0.31],  # chest
        [0.86, 1.46, 0.24, 0.19],  # neck base
        [1.08, 1.67, 0.15, 0.13],  # neck
        [1.28, 1.84, 0.17, 0.15],  # back of the head
        [1.52, 1.83, 0.15, 0.13],
        [1.72, 1.73, 0.085, 0.075],  # snout
        [1.82, 1.69, 0.02, 0.02],  # nose
    ]
)
#: spine joints by the x of their key: tail (base to tip), neck, head
_TAIL_JOINTS_X = (-1.20, -1.45, -1.65)
_NECK_X, _HEAD_X = 0.84, 1.20
_TAIL_BLEND, _NECK_BLEND = 0.07, 0.09
#: straight exit of a leg from the torso, in hole radii
_EXIT = 1.5
#: fillet radius of the leg path's corners, in ring radii
_BEND = 2.0

#: leg layouts: (name, hip x, side +1 = right (+z) / -1 = left, gait phase, angle of the hip
#: around the torso from straight down, radians; larger puts the leg farther out)
LAYOUTS = {
    2: dict(
        legs=(("l", -0.05, -1, 0.0, 0.8), ("r", -0.05, 1, 0.5, 0.8)),
        radius=0.13, duty=0.6,
    ),
    4: dict(
        legs=(
            ("fl", 0.42, -1, 0.25, 0.62), ("fr", 0.42, 1, 0.75, 0.62),
            ("hl", -0.58, -1, 0.0, 0.62), ("hr", -0.58, 1, 0.5, 0.62),
        ),
        radius=0.11, duty=0.7,
    ),
    6: dict(
        legs=(
            ("l1", 0.50, -1, 0.0, 0.55), ("r1", 0.50, 1, 0.5, 0.55),
            ("l2", -0.05, -1, 0.5, 1.0), ("r2", -0.05, 1, 0.0, 1.0),
            ("l3", -0.60, -1, 0.0, 0.55), ("r3", -0.60, 1, 0.5, 0.55),
        ),
        radius=0.085, duty=0.6,
    ),
}


@dataclass
class Leg:
    name: str
    side: int
    phase: float
    hip: np.ndarray  # (3,) rest hip joint
    knee: np.ndarray  # (3,) rest knee joint
    ankle: np.ndarray  # (3,) rest ankle joint
    bend: np.ndarray  # (3,) unit, knee side of the hip-ankle line, at rest
    bones: tuple  # (thigh, shin, foot) bone indices
    sole: np.ndarray  # (k,) vertex ids of the flat sole
    reach: float  # farthest sole vertex from the ankle along x (toe or heel)


@dataclass
class Creature:
    V: np.ndarray  # (n, 3) rest positions
    F: np.ndarray  # (m, 3) faces
    W: np.ndarray  # (n, B) skin weights, rows sum to 1
    bones: list  # names, index = column of W
    joints: dict  # name -> (3,) rest joint position (spine bones)
    legs: list  # of Leg
    duty: float
    groups: dict = field(default_factory=dict)


def _fillet_path(Q, radii, step=0.004):
    """Dense samples and unit tangents of polyline ``Q`` with its corners rounded by circular arcs.

    Parameters
    ----------
    Q : (k, 3) float64
        Corner points; the path starts at ``Q[0]`` and ends at ``Q[-1]``.
    radii : sequence of float
        Wanted fillet radius at each interior corner (reduced where a segment is too short).
    step : float
        Sample spacing.

    Returns
    -------
    P, T : (p, 3) float64
    u_corner : (k - 2,) float64
        Arc length at the middle of each fillet.
    """
    d = np.diff(Q, axis=0)
    seg = np.linalg.norm(d, axis=1)
    d = d / seg[:, None]
    pieces_P, pieces_T, u_corner = [], [], []
    cur = Q[0]
    u = 0.0

    def line(a, b, dirn):
        nonlocal u
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        x = np.linspace(0, 1, n, endpoint=False)[:, None]
        pieces_P.append(a + x * (b - a))
        pieces_T.append(np.repeat(dirn[None], n, 0))
        u += float(np.linalg.norm(b - a))

    for i in range(1, len(Q) - 1):
        din, dout = d[i - 1], d[i]
        phi = float(np.arccos(np.clip(din @ dout, -1.0, 1.0)))
        if phi < 1e-6:
            line(cur, Q[i], din)
            cur = Q[i]
            u_corner.append(u)
            continue
        t = min(radii[i - 1] * np.tan(phi / 2), 0.45 * seg[i - 1], 0.45 * seg[i])
        R = t / np.tan(phi / 2)
        a = Q[i] - t * din
        line(cur, a, din)
        axis = np.cross(din, dout)
        axis /= np.linalg.norm(axis)
        centre = a + R * np.cross(axis, din)
        n = max(2, int(np.ceil(R * phi / step)))
        ang = np.linspace(0, phi, n, endpoint=False)
        r0 = a - centre
        c, s_ = np.cos(ang)[:, None], np.sin(ang)[:, None]
        # Rodrigues rotation of r0 and din about axis (both perpendicular to it)
        pieces_P.append(centre + c * r0 + s_ * np.cross(axis, r0))
        pieces_T.append(c * din + s_ * np.cross(axis, din))
        u_corner.append(u + R * phi / 2)
        u += R * phi
        cur = Q[i] + t * dout
    line(cur, Q[-1], d[-1])
    pieces_P.append(Q[-1][None])
    pieces_T.append(d[-1][None])
    return np.concatenate(pieces_P), np.concatenate(pieces_T), np.array(u_corner)


def _arclength(P):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])


class _Spine:
    """The torso centreline by arc length: centre, tangent, up-normal and semi-axes."""

    def __init__(self):
        k = _SPINE
        chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(k[:, 0]), np.diff(k[:, 1])))])
        self._xy = CubicSpline(chord, k[:, :2], axis=0)
        self._ab = PchipInterpolator(chord, k[:, 2:], axis=0)
        self._key_param = chord
        x = np.linspace(0, chord[-1], 6001)
        P = self._xy(x)
        self._param = x
        self._s = _arclength(P)
        self.length = float(self._s[-1])
        self.key_s = np.interp(chord, x, self._s)

    def param(self, s):
        return np.interp(s, self._s, self._param)

    def s_at_x(self, xk):
        """Arc length of the spine key whose x is ``xk`` (must be a key x)."""
        i = int(np.argmin(np.abs(_SPINE[:, 0] - xk)))
        return float(self.key_s[i])

    def s_of_x(self, x):
        """Arc length where the centreline reaches ``x`` (the centreline's x is monotone)."""
        xs = self._xy(self._param)[:, 0]
        return float(np.interp(x, xs, self._s))

    def eval(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        u = self.param(s)
        xy = self._xy(u)
        d = self._xy(u, 1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        c = np.column_stack([xy, np.zeros(len(s))])
        t = np.column_stack([d, np.zeros(len(s))])
        up = np.column_stack([-d[:, 1], d[:, 0], np.zeros(len(s))])
        ab = self._ab(u)
        return c, t, up, ab[:, 0], ab[:, 1]

    def surface(self, s, theta):
        """Torso points ``(k, 3)`` at arc lengths ``s`` and angles ``theta`` (0 = up, pi/2 = +z)."""
        c, _, up, a, b = self.eval(s)
        z = np.array([0.0, 0.0, 1.0])
        return c + (a * np.cos(theta))[:, None] * up + (b * np.sin(theta))[:, None] * z

    def normal(self, s, theta, h=1e-4):
        """Outward unit normals ``(k, 3)`` of the torso (central differences of :meth:`surface`)."""
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        theta = np.atleast_1d(np.asarray(theta, dtype=np.float64))
        ds = self.surface(s + h, theta) - self.surface(s - h, theta)
        dt = self.surface(s, theta + h) - self.surface(s, theta - h)
        n = np.cross(dt, ds)  # e_theta x e_s points outward (e_theta turns from up towards +z)
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _smooth_partition(x, bounds, widths):
    """Weights ``(len(x), len(bounds) + 1)`` of consecutive intervals split at ``bounds``.

    Each column is a difference of smoothsteps centred on the bounds, so the
    rows sum to exactly 1 and a point farther than ``width`` from every bound
    has a single weight of exactly 1.
    """
    steps = [np.ones_like(x)]
    for b, w in zip(bounds, widths):
        steps.append(smoothstep((x - (b - w)) / (2 * w)))
    steps.append(np.zeros_like(x))
    steps = np.stack(steps, axis=1)
    return steps[:, :-1] - steps[:, 1:]


def _rmf(P, T, r0):
    """Rotation-minimizing frames along samples ``P`` with unit tangents ``T`` (double reflection)."""
    R = np.empty_like(P)
    R[0] = r0
    for j in range(len(P) - 1):
        v1 = P[j + 1] - P[j]
        c1 = v1 @ v1
        rL = R[j] - (2 / c1) * (v1 @ R[j]) * v1
        tL = T[j] - (2 / c1) * (v1 @ T[j]) * v1
        v2 = T[j + 1] - tL
        c2 = v2 @ v2
        R[j + 1] = rL - (2 / c2) * (v2 @ rL) * v2 if c2 > 1e-20 else rL
        R[j + 1] -= (R[j + 1] @ T[j + 1]) * T[j + 1]
        R[j + 1] /= np.linalg.norm(R[j + 1])
    return R


def _ring_faces(A, B):
    """Two triangles per quad between loops ``A`` and ``B`` (equal length, same direction)."""
    A1, B1 = np.roll(A, -1), np.roll(B, -1)
    return np.concatenate([np.stack([A, A1, B1], 1), np.stack([A, B1, B], 1)])


@lru_cache(maxsize=8)
def creature(legs: int, resolution: float) -> Creature:
    """Build (and cache) the rest creature; callers must not modify the returned arrays."""
    lay = LAYOUTS[legs]
    sp = _Spine()
    n_theta = max(12, 2 * int(round(20 * resolution)))
    n_s = max(24, int(round(90 * resolution)))
    L = sp.length
    s_ring = (np.arange(n_s) + 0.5) / n_s * L
    ds = L / n_s
    theta = 2 * np.pi * np.arange(n_theta) / n_theta
    S, TH = np.meshgrid(s_ring, theta, indexing="ij")
    torso = sp.surface(S.ravel(), TH.ravel())  # id = i * n_theta + j
    c_tip, t_tip, *_ = sp.eval([0.0, L])
    tail_tip, nose_tip = c_tip[0], c_tip[1]

    def tid(i, j):
        return i * n_theta + np.mod(j, n_theta)

    n_torso = n_s * n_theta
    verts = [torso, tail_tip[None], nose_tip[None]]
    TAIL_TIP, NOSE_TIP = n_torso, n_torso + 1
    n_next = n_torso + 2
    s_of = np.concatenate([S.ravel(), [0.0, L]])  # spine coordinate of torso vertices

    # -- holes in the torso grid ---------------------------------------------
    removed = np.zeros((n_s, n_theta), bool)  # quads removed
    holes = []
    r_t = lay["radius"]
    r_hole = 1.3 * r_t
    for name, hx, side, phase, th_off in lay["legs"]:
        sc = sp.s_of_x(hx)
        ic = int(np.argmin(np.abs(s_ring - sc)))
        thc = np.pi - side * th_off
        _, _, _, a, b = sp.eval([sc])
        dth = 2 * np.pi / n_theta * 0.5 * (a[0] + b[0])  # arc length of one angular cell
        ks = max(2, int(round(2 * r_hole / ds)))
        kt = max(2, int(round(2 * r_hole / dth)))
        i0 = ic - ks // 2
        j0 = int(round(thc / (2 * np.pi / n_theta))) - kt // 2
        # keep one full quad between holes and between a hole and the caps
        block = np.zeros_like(removed)
        jj = np.mod(np.arange(j0 - 1, j0 + kt + 1), n_theta)
        block[max(i0 - 1, 0) : i0 + ks + 1][:, jj] = True
        if i0 < 1 or i0 + ks > n_s - 2 or np.any(block & removed):
            raise AssertionError(f"leg {name}: hole does not fit at resolution {resolution}")
        removed[i0 : i0 + ks][:, np.mod(np.arange(j0, j0 + kt), n_theta)] = True
        loop_ij = (
            [(i0 + d, j0) for d in range(ks)]
            + [(i0 + ks, j0 + d) for d in range(kt)]
            + [(i0 + ks - d, j0 + kt) for d in range(ks)]
            + [(i0, j0 + kt - d) for d in range(kt)]
        )
        loop = np.array([tid(i, j) for i, j in loop_ij])
        s_c = (s_ring[i0] + s_ring[i0 + ks]) / 2
        th_c = (j0 + kt / 2) * 2 * np.pi / n_theta
        holes.append(dict(name=name, side=side, phase=phase, loop=loop, s=s_c, theta=th_c,
                          inner=[tid(i, j) for i in range(i0 + 1, i0 + ks) for j in range(j0 + 1, j0 + kt)]))

    # -- torso faces -----------------------------------------------------------
    faces = []
    ii, jj = np.meshgrid(np.arange(n_s - 1), np.arange(n_theta), indexing="ij")
    keep = ~removed[:-1].ravel()
    ii, jj = ii.ravel()[keep], jj.ravel()[keep]
    a, b = tid(ii, jj), tid(ii, jj + 1)
    c, d = tid(ii + 1, jj + 1), tid(ii + 1, jj)
    faces.append(np.stack([a, b, c], 1))
    faces.append(np.stack([a, c, d], 1))
    first = tid(0, np.arange(n_theta))
    last = tid(n_s - 1, np.arange(n_theta))
    faces.append(np.stack([np.full(n_theta, TAIL_TIP), np.roll(first, -1), first], 1))
    faces.append(np.stack([last, np.roll(last, -1), np.full(n_theta, NOSE_TIP)], 1))
    torso_faces = np.concatenate(faces)
    directed = set(map(tuple, np.concatenate([torso_faces[:, [0, 1]], torso_faces[:, [1, 2]],
                                               torso_faces[:, [2, 0]]]).tolist()))

    # -- spine weights -----------------------------------------------------------
    bones = ["root", "tail1", "tail2", "tail3", "neck", "head"]
    s_tail = [sp.s_of_x(x) for x in _TAIL_JOINTS_X]
    s_neck, s_head = sp.s_of_x(_NECK_X), sp.s_of_x(_HEAD_X)
    # along s: tail3 | tail2 | tail1 | root | neck | head
    bounds = [s_tail[2], s_tail[1], s_tail[0], s_neck, s_head]
    widths = [_TAIL_BLEND, _TAIL_BLEND, _TAIL_BLEND, _NECK_BLEND, _NECK_BLEND]
    Wsp = _smooth_partition(s_of, bounds, widths)[:, [3, 2, 1, 0, 4, 5]]
    joints = {
        "root": sp.eval([sp.s_of_x(0.0)])[0][0],
        "tail1": sp.eval([s_tail[0]])[0][0],
        "tail2": sp.eval([s_tail[1]])[0][0],
        "tail3": sp.eval([s_tail[2]])[0][0],
        "neck": sp.eval([s_neck])[0][0],
        "head": sp.eval([s_head])[0][0],
    }
    W_rows = [Wsp]

    # -- legs ------------------------------------------------------------------------
    leg_records = []
    r_k, r_a = 0.74 * r_t, 0.6 * r_t
    ankle_y = 1.15 * r_t
    foot_ax, foot_az, toe = 1.9 * r_a, 1.3 * r_a, 0.7 * r_a
    n_bones0 = len(bones)
    for h in holes:
        name, side, loop = h["name"], h["side"], h["loop"]
        P0 = sp.surface([h["s"]], [h["theta"]])[0]
        n0 = sp.normal([h["s"]], [h["theta"]])[0]
        t_sp = sp.eval([h["s"]])[1][0]
        e1 = t_sp - (t_sp @ n0) * n0
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n0, e1)
        hip = P0 - 0.9 * r_t * n0
        # leave the torso straight along its normal before bending down, so the tilting
        # rings of the bend cannot reach back into the body
        P1 = P0 + _EXIT * r_hole * n0
        zf = P1[2]
        height = hip[1] - ankle_y
        ankle = np.array([hip[0], ankle_y, zf])
        knee = np.array([hip[0] + 0.16 * height, ankle_y + 0.5 * height, zf])
        above = ankle + np.array([0.0, 0.45 * (knee[1] - ankle_y), 0.0])
        # polyline P0-P1-knee-above-ankle with circular fillets: the ring radius times the
        # path curvature stays well below one, so the tube never folds over itself
        Pd, Td, u_corner = _fillet_path(
            np.stack([P0, P1, knee, above, ankle]), [_BEND * r_hole, _BEND * r_k, _BEND * r_a]
        )
        ud = _arclength(Pd)
        u_knee = float(u_corner[1])
        u_ankle = float(ud[-1])
        N = len(loop)
        h_ring = 1.25 * 2 * np.pi * r_t / N
        n_r = max(6, int(round(u_ankle / h_ring)))
        u_r = np.arange(1, n_r + 1) * (u_ankle / n_r)
        Pr = np.column_stack([np.interp(u_r, ud, Pd[:, k]) for k in range(3)])
        Tr = np.column_stack([np.interp(u_r, ud, Td[:, k]) for k in range(3)])
        Pr[-1], Tr[-1] = ankle, np.array([0.0, -1.0, 0.0])
        Tr /= np.linalg.norm(Tr, axis=1, keepdims=True)
        E1 = _rmf(np.vstack([P0, Pr]), np.vstack([n0, Tr]), e1)[1:]
        E2 = np.cross(Tr, E1)
        # the hole loop as angles and radii in the tangent plane at P0
        rel = torso[loop] - P0
        alpha_h = np.unwrap(np.arctan2(rel @ e2, rel @ e1))
        rad_h = np.hypot(rel @ e1, rel @ e2)
        sgn = 1.0 if alpha_h[-1] > alpha_h[0] else -1.0
        alpha_u = alpha_h[0] + sgn * 2 * np.pi * np.arange(N) / N
        rad_prof = PchipInterpolator([0, 0.4 * u_knee, u_knee, u_ankle], [r_t, 1.06 * r_t, r_k, r_a])
        u_blend = min(3.0 * r_t, 0.6 * u_knee)
        rings = []
        for j in range(n_r):
            bl = float(smoothstep(u_r[j] / u_blend))
            al = (1 - bl) * alpha_h + bl * alpha_u
            rr = (1 - bl) * rad_h + bl * float(rad_prof(u_r[j]))
            rings.append(Pr[j] + rr[:, None] * (np.cos(al)[:, None] * E1[j] + np.sin(al)[:, None] * E2[j]))
        # foot: horizontal rings below the ankle, flaring into an ellipse, then the flat sole
        dirs = np.cos(alpha_u)[:, None] * E1[-1] + np.sin(alpha_u)[:, None] * E2[-1]
        ell = 1.0 / np.sqrt((dirs[:, 0] / foot_ax) ** 2 + (dirs[:, 2] / foot_az) ** 2)
        foot_f = (0.35, 0.65, 0.86, 1.0)
        u_foot = []
        for f in foot_f:
            g = float(smoothstep(f / 0.86))
            rr = (1 - g) * r_a + g * ell * (1.0 + 0.06 * np.sin(np.pi * f))
            centre = ankle + np.array([g * toe, -f * ankle_y, 0.0])
            ring = centre + rr[:, None] * dirs
            if f == 1.0:
                ring[:, 1] = 0.0
            rings.append(ring)
            u_foot.append(u_ankle + f * ankle_y)
        sole_centre = np.array([ankle[0] + toe, 0.0, ankle[2]])
        border = rings[-1]
        for sc_ in (0.68, 0.36):
            ring = sole_centre + sc_ * (border - sole_centre)
            ring[:, 1] = 0.0
            rings.append(ring)
            u_foot.append(u_ankle + ankle_y * (1.0 + 0.1 * (1 - sc_)))
        n_tube = len(rings)
        ids = n_next + np.arange(n_tube * N).reshape(n_tube, N)
        centre_id = n_next + n_tube * N
        n_next = centre_id + 1
        verts.append(np.concatenate(rings))
        verts.append(sole_centre[None])
        loops = [loop] + list(ids)
        lf = [_ring_faces(loops[k], loops[k + 1]) for k in range(n_tube)]
        lf.append(np.stack([ids[-1], np.roll(ids[-1], -1), np.full(N, centre_id)], 1))
        lf = np.concatenate(lf)
        # match orientation with the torso across the hole boundary
        if (int(loop[0]), int(loop[1])) in directed:
            lf = lf[:, ::-1]
        faces.append(lf)
        # weights along the leg: root | thigh | shin | foot
        u_all = np.concatenate([np.repeat(u_r, N), np.repeat(u_foot, N), [u_foot[-1]]])
        w_k = 0.25 * min(u_knee, u_ankle - u_knee)
        w_a = min(0.3 * ankle_y, 0.25 * (u_ankle - u_knee))
        u_h = 0.5 * u_knee
        step_h = smoothstep(u_all / u_h)
        step_k = smoothstep((u_all - (u_knee - w_k)) / (2 * w_k))
        step_a = smoothstep((u_all - (u_ankle - w_a)) / (2 * w_a))
        Wl = np.stack([1 - step_h, step_h - step_k, step_k - step_a, step_a], 1)
        n_leg = Wl.shape[0]
        k0 = len(bones)
        bones += [f"thigh_{name}", f"shin_{name}", f"foot_{name}"]
        W_rows.append((Wl, k0))
        sole = np.concatenate([ids[len(rings) - 3 :].ravel(), [centre_id]])
        V_sole_x = np.concatenate([r[:, 0] for r in rings[-3:]])
        bend = knee - hip
        axis = (ankle - hip) / np.linalg.norm(ankle - hip)
        bend = bend - (bend @ axis) * axis
        bend /= np.linalg.norm(bend)
        leg_records.append(
            Leg(name=name, side=side, phase=h["phase"], hip=hip, knee=knee, ankle=ankle, bend=bend,
                bones=(k0, k0 + 1, k0 + 2), sole=sole,
                reach=float(np.abs(V_sole_x - ankle[0]).max()))
        )
        assert n_leg == n_tube * N + 1

    V = np.concatenate(verts)
    n = V.shape[0]
    W = np.zeros((n, len(bones)))
    W[: n_torso + 2, :n_bones0] = W_rows[0]
    row = n_torso + 2
    for Wl, k0 in W_rows[1:]:
        W[row : row + Wl.shape[0], 0] = Wl[:, 0]
        W[row : row + Wl.shape[0], k0 : k0 + 3] = Wl[:, 1:]
        row += Wl.shape[0]
    for leg in leg_records:  # the soles are rigid with the foot, exactly
        W[leg.sole] = 0.0
        W[leg.sole, leg.bones[2]] = 1.0
    F = np.concatenate(faces).astype(np.int64)

    # drop the torso vertices inside the holes
    inner = np.concatenate([np.asarray(h["inner"], np.int64) for h in holes]) if holes else np.zeros(0, np.int64)
    keep = np.ones(n, bool)
    keep[inner] = False
    remap = -np.ones(n, np.int64)
    remap[keep] = np.arange(int(keep.sum()))
    assert np.all(remap[F] >= 0)
    F = remap[F]
    V, W, s_of_kept = V[keep], W[keep], np.concatenate([s_of, np.full(n - s_of.size, -1.0)])[keep]
    is_torso = np.zeros(n, bool)
    is_torso[: n_torso + 2] = True
    is_torso = is_torso[keep]
    for leg in leg_records:
        leg.sole = remap[leg.sole]

    # outward orientation: positive enclosed volume
    vol = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0
    if vol < 0:
        F = F[:, ::-1].copy()

    # groups
    groups = {f"foot_{leg.name}": leg.sole.copy() for leg in leg_records}
    groups["head"] = np.flatnonzero(is_torso & (W[:, 5] == 1.0))
    groups["tail"] = np.flatnonzero(is_torso & (s_of_kept <= s_tail[1]))
    pure_root = is_torso & (W[:, 0] == 1.0)
    # the body group: three whole rings of pure-root torso, away from the leg holes
    hole_s = np.array([h["s"] for h in holes])
    cand = [i for i in range(n_s) if np.all(np.abs(s_ring[i] - hole_s) > 3 * r_hole)
            and s_tail[0] + 0.3 < s_ring[i] < s_neck - 0.3]
    mid = 0.5 * (s_tail[0] + s_neck)
    ib = min(cand, key=lambda i: abs(s_ring[i] - mid)) if cand else int(np.argmin(np.abs(s_ring - mid)))
    body_old = np.concatenate([tid(i, np.arange(n_theta)) for i in (ib - 1, ib, ib + 1)])
    body = remap[body_old]
    body = body[body >= 0]
    groups["body"] = body[pure_root[body]]

    for arr in (V, F, W):
        arr.setflags(write=False)
    return Creature(V=V, F=F, W=W, bones=bones, joints=joints, legs=leg_records, duty=lay["duty"], groups=groups)
