"""Ground paths as smoothing B-splines, parametrized by arc length, with local frames (paper §4.2).

A :class:`GroundPath` is a planar cubic B-spline in the ground plane of an up
axis.  It answers positions, unit tangents and local frames
``(tangent, up, binormal)`` at arc lengths, and the arc length of the point
nearest to given points.  Beyond its ends the path continues along the end
tangents, so arc lengths outside ``[0, length]`` are well defined.

Examples
--------
>>> import numpy as np
>>> p = GroundPath.fit(np.array([[0., 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]))
>>> round(p.length, 6)
3.0
>>> p.position([1.5]).round(6).tolist()
[[1.5, 0.0, 0.0]]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import interpolate

from ...core.errors import FormatError, UsageError
from ..transforms import up_basis

__all__ = ["GroundPath", "read_points", "ground_points", "frame_transforms"]


def ground_points(points, up: str = "+Y") -> np.ndarray:
    """Ground-plane points (k, 3) from 2-D ground coordinates (k, 2) or 3-D points (k, 3) (projected)."""
    u, e1, e2 = up_basis(up)
    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] not in (2, 3):
        raise UsageError(f"path points: expected (k, 2) or (k, 3) numbers, got shape {P.shape}")
    if P.shape[1] == 2:
        return P[:, :1] * e1 + P[:, 1:2] * e2
    return P - (P @ u)[:, None] * u


def read_points(path) -> np.ndarray:
    """Read path points from CSV (2 or 3 numeric columns, an optional header) or JSON.

    JSON may be a list of points or an object with a ``points`` list.

    Returns
    -------
    (k, 2) or (k, 3) float64
    """
    import json

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FormatError(path, "path file not found") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise FormatError(path, f"expected JSON, got a syntax error ({e.msg})", e.lineno) from None
        if isinstance(data, dict):
            data = data.get("points")
        try:
            P = np.asarray(data, float)
        except (TypeError, ValueError):
            P = np.empty((0,))
        if P.ndim != 2 or P.shape[1] not in (2, 3):
            raise FormatError(path, f"expected a list of points of 2 or 3 numbers, got shape {P.shape}")
    elif path.suffix.lower() in (".csv", ".txt"):
        rows = []
        for ln, line in enumerate(text.splitlines(), 1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            cells = [c for c in s.replace(";", ",").replace("\t", ",").split(",")]
            try:
                rows.append([float(c) for c in cells])
            except ValueError:
                if not rows and ln == 1:
                    continue  # a header line
                raise FormatError(path, f"expected numbers, got {s!r}", ln) from None
            if len(rows[-1]) not in (2, 3) or len(rows[-1]) != len(rows[0]):
                raise FormatError(path, f"expected 2 or 3 columns like the first row, got {len(rows[-1])}", ln)
        P = np.asarray(rows, float)
    else:
        raise FormatError(path, f"expected a .csv or .json path file, got {path.suffix or 'no extension'!r}")
    if len(P) < 2:
        raise FormatError(path, f"expected at least 2 path points, got {len(P)}")
    if not np.all(np.isfinite(P)):
        raise FormatError(path, "expected finite coordinates, got NaN or inf")
    return P


class GroundPath:
    """A planar smoothing B-spline, parametrized by arc length.

    Build with :meth:`fit`.  Attributes: ``length``, ``up`` (3,), ``u_params``
    (the spline parameter of each fitted point).
    """

    def __init__(self, tck, up_vec, s_table, u_table):
        self._tck = tck
        self.u = up_vec
        self._s = s_table
        self._uu = u_table
        self.length = float(s_table[-1])

    @classmethod
    def fit(cls, points, up: str = "+Y", smoothing: float = 0.0, degree: int = 3) -> "GroundPath":
        """Fit a path through ground points.

        Parameters
        ----------
        points : (k, 2) or (k, 3) float64
            Ground coordinates or 3-D points (projected onto the ground).
        up : str
        smoothing : float
            RMS deviation allowed per point (world units); 0 interpolates.
        degree : int
            Spline degree (reduced for few points).
        """
        u_vec, e1, e2 = up_basis(up)
        G = ground_points(points, up)
        A = np.stack([G @ e1, G @ e2])
        # drop consecutive duplicates (splprep needs distinct points)
        keep = np.r_[True, np.linalg.norm(np.diff(A, axis=1), axis=0) > 1e-12]
        A = A[:, keep]
        k = A.shape[1]
        if k < 2:
            raise UsageError(f"path: expected at least 2 distinct points, got {k}")
        deg = int(min(degree, k - 1))
        chord = np.r_[0, np.cumsum(np.linalg.norm(np.diff(A, axis=1), axis=0))]
        uparam = chord / chord[-1]
        s = float(smoothing) ** 2 * k
        tck, uu = interpolate.splprep(list(A), u=uparam, k=deg, s=s)
        # arc-length table
        ug = np.linspace(0, 1, max(512, 16 * k))
        d = np.array(interpolate.splev(ug, tck, der=1))
        sp = np.linalg.norm(d, axis=0)
        st = np.r_[0, np.cumsum(0.5 * (sp[1:] + sp[:-1]) * np.diff(ug))]
        obj = cls((tck, e1, e2), u_vec, st, ug)
        obj.u_params = uu
        obj.fit_points = A.T[:, :1] * e1 + A.T[:, 1:2] * e2
        return obj

    # --- evaluation -----------------------------------------------------
    def _eval(self, uparam, der=0):
        tck, e1, e2 = self._tck
        a, b = interpolate.splev(np.asarray(uparam, float), tck, der=der)
        return np.asarray(a)[..., None] * e1 + np.asarray(b)[..., None] * e2

    def param_at(self, s) -> np.ndarray:
        """Spline parameter at arc lengths ``s`` (clamped to the path)."""
        return np.interp(np.clip(s, 0, self.length), self._s, self._uu)

    def arclength_at(self, uparam) -> np.ndarray:
        """Arc length at spline parameters ``uparam`` in [0, 1]."""
        return np.interp(uparam, self._uu, self._s)

    def tangent(self, s) -> np.ndarray:
        """Unit tangents (k, 3) at arc lengths ``s`` (end tangents beyond the ends)."""
        d = self._eval(self.param_at(np.atleast_1d(s)), der=1)
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        n[n == 0] = 1
        return d / n

    def position(self, s) -> np.ndarray:
        """Points (k, 3) at arc lengths ``s``, continued along the end tangents outside ``[0, length]``."""
        s = np.atleast_1d(np.asarray(s, float))
        sc = np.clip(s, 0, self.length)
        P = self._eval(self.param_at(sc))
        extra = s - sc
        if np.any(extra != 0):
            P = P + extra[:, None] * self.tangent(sc)
        return P

    def frames(self, s) -> np.ndarray:
        """Local frames (k, 3, 3) with columns ``(tangent, up, binormal)``, binormal = tangent × up."""
        t = self.tangent(s)
        u = np.broadcast_to(self.u, t.shape)
        b = np.cross(t, u)
        return np.stack([t, u, b], axis=-1)

    def project(self, P, samples: int = 2048) -> np.ndarray:
        """Arc length of the nearest path point to each point ``P`` (k, 3) (ground distance)."""
        P = np.atleast_2d(np.asarray(P, float))
        P = P - (P @ self.u)[:, None] * self.u
        s = np.linspace(0, self.length, samples)
        Q = self.position(s)
        out = np.empty(len(P))
        for i0 in range(0, len(P), 256):
            d = np.linalg.norm(P[i0:i0 + 256, None] - Q[None], axis=-1)
            j = d.argmin(1)
            out[i0:i0 + 256] = s[j]
        # refine by projecting onto the local tangent
        T = self.tangent(out)
        out = out + np.einsum("ij,ij->i", P - self.position(out), T)
        return np.clip(out, 0, self.length)

    def distance(self, P) -> np.ndarray:
        """Ground distance (k,) from points to the path (the path only, not its extensions)."""
        P = np.atleast_2d(np.asarray(P, float))
        G = P - (P @ self.u)[:, None] * self.u
        s = np.linspace(0, self.length, 4096)
        Q = self.position(s)
        return np.array([np.linalg.norm(Q - g, axis=1).min() for g in G])


def frame_transforms(path_from: GroundPath, s_from, path_to: GroundPath, s_to) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transforms taking the local frame at ``s_from`` on one path to the frame at ``s_to`` on another.

    Returns
    -------
    R : (k, 3, 3) float64
        Rotations about the up axis.
    t : (k, 3) float64
        Translations: ``x' = R x + t`` moves ``path_from(s_from)`` onto ``path_to(s_to)``.
    """
    Fa = path_from.frames(s_from)
    Fb = path_to.frames(s_to)
    R = Fb @ np.swapaxes(Fa, -1, -2)
    pa = path_from.position(s_from)
    pb = path_to.position(s_to)
    t = pb - np.einsum("kij,kj->ki", R, pa)
    return R, t
