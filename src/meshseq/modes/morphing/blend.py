"""Spacetime morphing (paper §4.5): blend a source sequence into a target in shape and motion.

Both sequences must share connectivity, come with a vertex correspondence, or
come with a surface map (:mod:`meshseq.correspond`, ``meshseq correspond``) by
which the target is resampled on the source connectivity first (the paper's
compatible remeshing).  The target is aligned rigidly (best rigid transform of its
frame ``a_t`` onto the source's frame ``a_s``, or a given 4×4 matrix), then the
two morph intervals — of any lengths — are sampled at ``N`` blended frames: the
source uniformly, the target through a time warp (uniform, or piecewise linear
through matched frame pairs), with the blend parameter ``t`` from the schedule
(``i / (N − 1)``, or its smoothstep).  Per blended frame and vertex, the local frames of the two
samples (:func:`meshseq.geometry.local_frames`) are interpolated through the
quaternion log of their relative rotation, the Laplacian coordinates expressed
in those frames are interpolated linearly (where the two frames differ by more than 120° -- a
mismatch, not a turn -- the world δ blend linearly instead, smoothly from 60°), and the mesh is
reconstructed from ``δ(t) = R(t) δ_local(t)`` by one sparse least-squares solve (uniform
Laplacian: one factorization serves every frame).  A faint pull towards the
linearly blended positions fixes the translation and the lowest frequencies
(blended δ are not exactly integrable, and without it the shape drifts by ~12 %
of the diagonal, differently in every frame: the horse→elephant morph jittered
2× its inputs at 1e-8, 0.97× at 1e-5); at ``t = 0`` and ``t = 1`` the
reconstruction returns the source and target frames exactly.  Constraints
(planted footprints) are kept at their frames by strong soft constraints.

The output is the source before its interval, the ``N`` blended frames, then
the aligned target after its interval.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...core.errors import ConstraintError, FormatError
from ..transforms import similarity_fit
from ...geometry import local_frames
from ...rotations.quaternion import log_to_matrix, matrix_to_log
from ...geometry import laplacian, one_rings
from ...linalg import factor_spd
from ..footprints.detect import detect_all
from ...correspond import resample

__all__ = ["check_compatible", "read_correspondence", "time_warp", "blend_weights", "sample_frames", "sample_at",
           "blend_frame", "MorphSolver", "morph"]

#: weight (relative to the mean diagonal of LᵀL) pulling towards the linear blend (ties the lowest
#: frequencies, which inconsistent blended δ leave free to drift from frame to frame)
ANCHOR_WEIGHT = 1e-5
#: relative rotation of a vertex's two local frames (degrees) from which its Laplacian coordinates blend
#: linearly instead of through the interpolated rotation (smoothstep in between).  Horse -> remeshed
#: elephant: triangles turned against both inputs, worst frame, 456 with rotations everywhere, 127 with
#: (60, 120), 195 with (90, 150), 122 with (30, 90) (but the shape then follows the linear blend more:
#: halfway frame 1.4 % of the diagonal from it, against 2.5 %), 131 with δ linear everywhere
ROTATION_BLEND_DEGREES = (60.0, 120.0)
#: weight (relative to the mean diagonal of LᵀL) of kept constraints
CONSTRAINT_WEIGHT = 1e4


def read_correspondence(path, n_source: int) -> np.ndarray:
    """Per source vertex, the index of the corresponding target vertex (``.npy`` or whitespace text)."""
    from pathlib import Path

    p = Path(path)
    try:
        a = np.load(p) if p.suffix.lower() == ".npy" else np.loadtxt(p, dtype=np.int64, ndmin=1)
    except FileNotFoundError:
        raise FormatError(p, "correspondence file not found") from None
    except ValueError as e:
        raise FormatError(p, f"expected one integer vertex index per line, got an unreadable value ({e})") from None
    a = np.asarray(a).ravel()
    if a.dtype.kind not in "iu":
        raise FormatError(p, f"expected integer vertex indices, got dtype {a.dtype}")
    if len(a) != n_source:
        raise FormatError(p, f"expected {n_source} indices (one per source vertex), got {len(a)}")
    return a.astype(np.int64)


def _face_key(F):
    G = np.sort(F, axis=1)
    return np.unique(G, axis=0)


def check_compatible(source, target, correspondence=None) -> np.ndarray:
    """Vertex order taking target vertices to source vertices; raises when connectivities differ."""
    ns, nt = source.n_vertices, target.n_vertices
    hint = ("spacetime morphing needs both sequences on one connectivity: remesh them compatibly first "
            "(cross-parameterization, paper §4.5) or give morph.correspondence")
    if correspondence is None:
        if ns != nt or source.n_faces != target.n_faces:
            raise ConstraintError(
                f"morph: source has {ns} vertices / {source.n_faces} faces, target has {nt} / {target.n_faces}; {hint}")
        perm = np.arange(ns)
    else:
        perm = np.asarray(correspondence, np.int64)
        if perm.min() < 0 or perm.max() >= nt or len(np.unique(perm)) != ns:
            raise ConstraintError(f"morph.correspondence: expected {ns} distinct target vertex indices in 0..{nt - 1}")
    inv = -np.ones(nt, np.int64)
    inv[perm] = np.arange(ns)
    Ft = inv[target.faces]
    if np.any(Ft < 0) or len(Ft) != source.n_faces or not np.array_equal(_face_key(Ft), _face_key(source.faces)):
        raise ConstraintError(f"morph: the source and target faces differ (same vertex count, other triangles); {hint}")
    return perm


def time_warp(source_interval, target_interval, n: int, pairs=()) -> tuple[np.ndarray, np.ndarray]:
    """Source and target times ``(n,)`` of the ``n`` blended frames.

    The source interval is sampled uniformly.  The target time follows the source time through the
    piecewise-linear map through ``(a_s, a_t)``, the matched ``pairs`` ``(source frame, target frame)``
    and ``(b_s, b_t)``: with no pairs, a uniform warp (the target interval sampled uniformly too); with
    pairs, a target that runs faster or slower in places (a stride that takes 10 frames in one
    sequence and 14 in the other).

    Examples
    --------
    >>> s, t = time_warp((0, 10), (0, 20), 3)
    >>> s.tolist(), t.tolist()
    ([0.0, 5.0, 10.0], [0.0, 10.0, 20.0])
    >>> time_warp((0, 10), (0, 20), 3, pairs=[(5, 15)])[1].tolist()
    [0.0, 15.0, 20.0]
    """
    (a_s, b_s), (a_t, b_t) = source_interval, target_interval
    P = np.array([(a_s, a_t)] + [tuple(p) for p in pairs] + [(b_s, b_t)], float)
    if np.any(np.diff(P[:, 0]) <= 0) or np.any(np.diff(P[:, 1]) <= 0):
        raise ConstraintError(f"morph.time_pairs: expected pairs strictly increasing in both frames and inside "
                              f"the intervals ({a_s}..{b_s} and {a_t}..{b_t}), got {[list(map(int, p)) for p in pairs]}")
    s = np.linspace(a_s, b_s, n)
    return s, np.interp(s, P[:, 0], P[:, 1])


def blend_weights(n: int, schedule: str = "linear") -> np.ndarray:
    """Blend parameter ``t`` (0 → source, 1 → target) of the ``n`` blended frames.

    ``"linear"``: ``t = i / (n − 1)``; ``"smoothstep"``: ``3t² − 2t³`` of that (the change of shape starts
    and ends gently).
    """
    t = np.linspace(0.0, 1.0, n)
    if schedule == "linear":
        return t
    if schedule == "smoothstep":
        return t * t * (3 - 2 * t)
    raise ConstraintError(f"morph.blend: expected 'linear' or 'smoothstep', got {schedule!r}")


def sample_at(Vs, times) -> np.ndarray:
    """Frames at fractional ``times`` (linear between neighbouring frames) → (len(times), nv, 3)."""
    x = np.asarray(times, float)
    i0 = np.clip(np.floor(x).astype(int), 0, len(Vs) - 1)
    i1 = np.minimum(i0 + 1, len(Vs) - 1)
    w = (x - i0)[:, None, None]
    return (1 - w) * Vs[i0] + w * Vs[i1]


def sample_frames(Vs, a: int, b: int, n: int) -> np.ndarray:
    """``n`` frames sampled uniformly over ``[a, b]`` (linear between neighbouring frames) → (n, nv, 3)."""
    return sample_at(Vs[: b + 1], np.linspace(a, b, n))


def blend_frame(L, F, rings, Vs_, Vt_, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Blended differential coordinates ``δ(t)`` (n, 3) and linear blend (n, 3) of two frames."""

    Fs = local_frames(Vs_, F, rings)
    Ft = local_frames(Vt_, F, rings)
    Ls, Lt = L @ Vs_, L @ Vt_
    ds = Fs.transpose(0, 2, 1) @ Ls[:, :, None]
    dt = Ft.transpose(0, 2, 1) @ Lt[:, :, None]
    log = matrix_to_log(Fs.transpose(0, 2, 1) @ Ft)
    Rt = Fs @ log_to_matrix(t * log)
    d = (Rt @ ((1 - t) * ds + t * dt))[:, :, 0]
    # frames turned by more than 120° are not turns of one surface but a mismatch
    # (a folded patch of the map, a frame on the other side): the geodesic path through a sideways
    # orientation turns triangles that face like neither input, so those vertices blend δ linearly
    lo, hi = np.radians(ROTATION_BLEND_DEGREES)
    w = np.clip((2 * np.linalg.norm(log, axis=1) - lo) / (hi - lo), 0.0, 1.0)[:, None]
    w = w * w * (3 - 2 * w)
    return (1 - w) * d + w * ((1 - t) * Ls + t * Lt), (1 - t) * Vs_ + t * Vt_


class MorphSolver:
    """Reconstruct meshes from differential coordinates: factor once per constraint set, solve many.

    Parameters
    ----------
    V : (n, 3) float64
        Geometry for the Laplacian (only used for ``kind="cotan"``).
    F : (m, 3) int64
    kind : {"uniform", "cotan"}
    """

    def __init__(self, V, F, kind: str = "uniform"):

        self.F = F
        self.n = len(V)
        self.L = laplacian(V, F, kind).tocsc()
        self.rings = one_rings(F, self.n)
        self.LtL = (self.L.T @ self.L).tocsc()
        self.scale = float(self.LtL.diagonal().mean())
        self._factors = {}

    def _factor(self, ids: tuple):
        if ids not in self._factors:

            w = np.full(self.n, ANCHOR_WEIGHT * self.scale)
            if ids:
                w[list(ids)] += CONSTRAINT_WEIGHT * self.scale
            self._factors[ids] = (factor_spd(self.LtL + sp.diags(w)), w)
        return self._factors[ids]

    def solve(self, delta, anchor, constrained=None, positions=None) -> np.ndarray:
        """Least-squares mesh ``(n, 3)`` for ``δ``: ``‖Lx − δ‖² + ε‖x − anchor‖² (+ strong ‖x_C − p_C‖²)``."""
        ids = tuple(sorted(int(i) for i in constrained)) if constrained is not None and len(constrained) else ()
        f, w = self._factor(ids)
        target = np.array(anchor, float)
        if ids:
            target[list(ids)] = positions
        rhs = self.L.T @ delta + w[:, None] * target
        return f.solve(rhs)


def _align_matrix(source, target, a_s, a_t, align):
    if isinstance(align, str):
        if align == "none":
            return np.eye(3), np.zeros(3)
        _, R, t = similarity_fit(target.vertices[a_t], source.vertices[a_s], scale=False)
        return R, t
    M = np.asarray(align, float)
    if M.shape != (4, 4):
        raise ConstraintError(f"morph.align: expected a 4x4 matrix, got shape {M.shape}")
    return M[:3, :3], M[:3, 3]


def morph(source, target, source_interval, target_interval, frames: int | None = None, align="rigid",
          correspondence=None, feet: dict | None = None, detect=None, constraints=(), laplacian: str = "uniform",
          surface_map=None, time_pairs=(), blend: str = "linear"):
    """Spacetime morphing end to end.

    Parameters
    ----------
    source, target : MeshSequence
    source_interval, target_interval : (a, b)
        Inclusive frame ranges (their lengths may differ).
    frames : int, optional
        Number of blended frames (default: the mean of the interval lengths).
    align : "rigid", "none" or (4, 4)
    correspondence : (n,) int, optional
        Target vertex per source vertex.
    surface_map : SurfaceMap, optional
        A map of the source onto a target of other connectivity (``meshseq correspond``): the target
        is resampled on the source connectivity, every frame, before anything else.
    time_pairs : sequence of (source frame, target frame)
        Matched frames inside the intervals (see :func:`time_warp`); none: a uniform warp.
    blend : {"linear", "smoothstep"}
        The blend schedule (:func:`blend_weights`).
    feet : dict of str to (k,) int, optional
        Handles whose footprints (detected in the blended frames) are kept planted.
    detect : dict, optional
        Footprint detection parameters.
    constraints : list of (ids, (a, b))
        Keep these vertices planted (at their mean blended pose) over output frames a..b.
    laplacian : {"uniform", "cotan"}

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """

    a_s, b_s = map(int, source_interval)
    a_t, b_t = map(int, target_interval)
    for name, (a, b), seq in (("source_interval", (a_s, b_s), source), ("target_interval", (a_t, b_t), target)):
        if not 0 <= a < b < seq.n_frames:
            raise ConstraintError(f"morph.{name}: expected 0 <= a < b < {seq.n_frames}, got [{a}, {b}]")
    if surface_map is not None:

        if surface_map.n_source != source.n_vertices or not np.array_equal(surface_map.source_faces, source.faces):
            raise ConstraintError(f"morph.surface_map: made for a source of {surface_map.n_source} vertices / "
                                  f"{len(surface_map.source_faces)} faces, the source has {source.n_vertices} / "
                                  f"{source.n_faces} (or other faces)")
        if correspondence is not None:
            raise ConstraintError("morph: give surface_map or correspondence, not both")
        target = resample(target, surface_map)
    perm = check_compatible(source, target, correspondence)
    Vt_all = target.vertices[:, perm]
    tseq = target.replace(vertices=Vt_all, faces=source.faces)
    R, tr = _align_matrix(source, tseq, a_s, a_t, align)
    Vt_all = Vt_all @ R.T + tr
    N = int(frames) if frames else int(round(((b_s - a_s + 1) + (b_t - a_t + 1)) / 2))
    N = max(N, 2)
    s_times, t_times = time_warp((a_s, b_s), (a_t, b_t), N, time_pairs)
    S = sample_at(source.vertices, s_times)
    Tg = sample_at(Vt_all, t_times)
    solver = MorphSolver(source.vertices[a_s], source.faces, laplacian)
    ts = blend_weights(N, blend)
    deltas, anchors, out = [], [], np.empty_like(S)
    for i, t in enumerate(ts):
        d, anc = blend_frame(solver.L, source.faces, solver.rings, S[i], Tg[i], float(t))
        deltas.append(d)
        anchors.append(anc)
        out[i] = solver.solve(d, anc)
    head = source.vertices[:a_s]
    tail = Vt_all[b_t + 1:]
    off = len(head)
    # constraints: explicit ones plus footprints detected in the blend
    cons = [(np.asarray(ids, np.int64), (int(a), int(b))) for ids, (a, b) in constraints]
    kept_fp = {}
    if feet:
        blend_seq = source.replace(vertices=out)
        for name, fps in detect_all(blend_seq, feet, **(detect or {})).items():
            kept_fp[name] = [(fp.start + off, fp.end + off) for fp in fps]
            cons += [(np.asarray(feet[name], np.int64), (fp.start + off, fp.end + off)) for fp in fps]
    per_frame: dict[int, list] = {}
    for ids, (a, b) in cons:
        lo, hi = max(a - off, 0), min(b - off, N - 1)
        if lo > hi:
            raise ConstraintError(f"morph constraint frames [{a}, {b}] lie outside the blended frames "
                                  f"[{off}, {off + N - 1}]")
        H = out[lo:hi + 1, ids]
        M = H.mean(0)
        _, Rr, trr = similarity_fit(H[0], M, scale=False) if len(ids) >= 3 else (1, np.eye(3), M.mean(0) - H[0].mean(0))
        P = H[0] @ Rr.T + trr  # a rigid mean pose
        for i in range(lo, hi + 1):
            per_frame.setdefault(i, []).append((ids, P))
    for i, lst in per_frame.items():
        ids = np.concatenate([x[0] for x in lst])
        pos = np.concatenate([x[1] for x in lst])
        ids, first = np.unique(ids, return_index=True)
        out[i] = solver.solve(deltas[i], anchors[i], ids, pos[first])
    Vs = np.concatenate([head, out, tail])
    res = source.replace(vertices=Vs, name=(source.name or "source") + "_morph")
    report = {
        "morph": {
            "source_interval": [a_s, b_s], "target_interval": [a_t, b_t], "blended_frames": N,
            "output_frames": int(len(Vs)), "blend_start": off,
            "alignment": {"rotation": R.tolist(), "translation": tr.tolist()},
            "time_warp": {"pairs": [list(map(int, p)) for p in time_pairs], "target_times": t_times.round(6).tolist()},
            "blend": blend, "remeshed_target": surface_map is not None,
            "constrained_frames": sorted(int(i + off) for i in per_frame),
            "footprints": kept_fp,
        }
    }
    return res, report
