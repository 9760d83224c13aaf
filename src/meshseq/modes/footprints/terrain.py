"""Terrains for footprint placement: analytic built-ins and triangle meshes queried by ray casting.

Every terrain is a height field over the ground plane of an up axis: ``height(P)``
is the height (along ``up``) of the surface under each point, ``normal(P)`` its
unit normal there, ``project(P)`` the surface point under each point.  Built-ins:

- :class:`PlaneTerrain` — flat at ``height``;
- :class:`StairsTerrain` — steps of ``step_height`` and ``step_depth`` along a
  ground ``direction``, the first riser at ``start`` (signed distance along the
  direction), optionally at most ``steps`` steps;
- :class:`SlopeTerrain` — flat before ``start``, then rising at ``angle_degrees``;
- :class:`BumpsTerrain` — ``height + amplitude · sin(2πa/λ) · sin(2πb/λ)``;
- :class:`MeshTerrain` — any triangle mesh (an OBJ file), heights found by
  casting rays down along −up (vectorized; the topmost hit counts).

Examples
--------
>>> import numpy as np
>>> st = StairsTerrain(step_height=0.1, step_depth=0.5, start=1.0)
>>> st.height(np.array([[0.5, 9, 0], [1.2, 9, 0], [1.7, 9, 0]])).round(6).tolist()
[0.0, 0.1, 0.2]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...core.errors import ConstraintError, UsageError
from ...core.sequence import validate_mesh
from ...io import load
from ..sections import TerrainSpec
from ..transforms import up_basis

__all__ = [
    "Terrain",
    "PlaneTerrain",
    "StairsTerrain",
    "SlopeTerrain",
    "BumpsTerrain",
    "MeshTerrain",
    "make_terrain",
]


class Terrain:
    """Base class: a height field over the ground plane of ``up``.

    Parameters
    ----------
    up : str
        Up axis name (``"+Y"`` default).
    offset : (3,) float
        World translation of the whole terrain.
    """

    def __init__(self, up: str = "+Y", offset=(0.0, 0.0, 0.0)):
        self.up = up
        self.u, self.e1, self.e2 = up_basis(up)
        self.offset = np.asarray(offset, float)

    # ground coordinates (a, b) and height h of world points, relative to the offset
    def _split(self, P):
        P = np.atleast_2d(np.asarray(P, float)) - self.offset
        return P @ self.e1, P @ self.e2, P @ self.u

    def _h(self, a, b):  # height field in local coordinates
        raise NotImplementedError

    def _grad(self, a, b):  # (dh/da, dh/db)
        raise NotImplementedError

    def height(self, P) -> np.ndarray:
        """Surface height (along up, in world units) under points ``P`` (k, 3) → (k,)."""
        a, b, _ = self._split(P)
        return self._h(a, b) + self.offset @ self.u

    def normal(self, P) -> np.ndarray:
        """Unit surface normal (k, 3) under points ``P`` (k, 3), pointing to the up side."""
        a, b, _ = self._split(P)
        ga, gb = self._grad(a, b)
        N = self.u[None] - ga[:, None] * self.e1[None] - gb[:, None] * self.e2[None]
        return N / np.linalg.norm(N, axis=1, keepdims=True)

    def project(self, P) -> np.ndarray:
        """Surface points (k, 3) straight below (or above) ``P`` along the up axis."""
        P = np.atleast_2d(np.asarray(P, float))
        h = self.height(P)
        return P + (h - P @ self.u)[:, None] * self.u[None]

    def to_mesh(self, lo, hi, resolution: int = 64) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of the terrain over the ground box spanned by world points ``lo``, ``hi``.

        Returns
        -------
        V : (n, 3) float64
        F : (m, 3) int64
        """
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        a0, a1 = sorted([(lo - self.offset) @ self.e1, (hi - self.offset) @ self.e1])
        b0, b1 = sorted([(lo - self.offset) @ self.e2, (hi - self.offset) @ self.e2])
        na = nb = int(resolution)
        A, B = np.meshgrid(np.linspace(a0, a1, na), np.linspace(b0, b1, nb), indexing="ij")
        a, b = A.ravel(), B.ravel()
        H = self._h(a, b)
        V = a[:, None] * self.e1 + b[:, None] * self.e2 + H[:, None] * self.u + self.offset
        idx = np.arange(na * nb).reshape(na, nb)
        q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
        F = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
        # orient faces so their normals point up
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        flip = n @ self.u < 0
        F[flip] = F[flip][:, ::-1]
        return V, F.astype(np.int64)


class PlaneTerrain(Terrain):
    """Flat ground at ``height``."""

    def __init__(self, height: float = 0.0, up: str = "+Y", offset=(0.0, 0.0, 0.0)):
        super().__init__(up, offset)
        self.h0 = float(height)

    def _h(self, a, b):
        return np.full(np.shape(a), self.h0)

    def _grad(self, a, b):
        return np.zeros(np.shape(a)), np.zeros(np.shape(a))


class _Directional(Terrain):
    def __init__(self, direction=(1.0, 0.0, 0.0), start: float = 0.0, height: float = 0.0, up: str = "+Y",
                 offset=(0.0, 0.0, 0.0)):
        super().__init__(up, offset)
        d = np.asarray(direction, float)
        d2 = np.array([d @ self.e1, d @ self.e2])
        nrm = np.linalg.norm(d2)
        if nrm == 0:
            raise UsageError(f"terrain direction: expected a vector with a ground component, got {list(d)}")
        self.d2 = d2 / nrm
        self.start = float(start)
        self.h0 = float(height)

    def _s(self, a, b):
        return a * self.d2[0] + b * self.d2[1] - self.start


class StairsTerrain(_Directional):
    """Stairs: flat treads of ``step_depth``, risers of ``step_height``, the first riser at ``start``."""

    def __init__(self, step_height: float = 0.1, step_depth: float = 0.4, steps: int | None = None, **kw):
        super().__init__(**kw)
        if step_depth <= 0:
            raise UsageError(f"stairs step_depth: expected > 0, got {step_depth}")
        self.step_height = float(step_height)
        self.step_depth = float(step_depth)
        self.steps = steps

    def step_index(self, P) -> np.ndarray:
        """Number of risers climbed at each point (0 before the stairs)."""
        a, b, _ = self._split(P)
        return self._k(a, b)

    def _k(self, a, b):
        s = self._s(a, b)
        k = np.where(s >= 0, np.floor(s / self.step_depth) + 1, 0)
        if self.steps is not None:
            k = np.minimum(k, self.steps)
        return k

    def _h(self, a, b):
        return self.h0 + self.step_height * self._k(a, b)

    def _grad(self, a, b):
        return np.zeros(np.shape(a)), np.zeros(np.shape(a))

    def to_mesh(self, lo, hi, resolution: int = 64):
        """Stairs with vertical risers over the ground box of ``lo``, ``hi`` (a grid along the stair direction)."""
        lo = np.asarray(lo, float) - self.offset
        hi = np.asarray(hi, float) - self.offset
        d2 = self.d2
        p2 = np.array([-d2[1], d2[0]])
        corners = np.array([[a, b] for a in (lo @ self.e1, hi @ self.e1) for b in (lo @ self.e2, hi @ self.e2)])
        s_rng = corners @ d2
        w_rng = corners @ p2
        s0, s1 = s_rng.min(), s_rng.max()
        n_max = self.steps if self.steps is not None else int(np.ceil(max(s1 - self.start, 0) / self.step_depth)) + 1
        risers = self.start + self.step_depth * np.arange(n_max)
        risers = risers[(risers > s0) & (risers < s1)]
        eps = 1e-6 * max(self.step_depth, 1e-12)
        s = np.unique(np.concatenate([[s0, s1], risers - eps, risers]))
        w = np.linspace(w_rng.min(), w_rng.max(), 2)
        S, W = np.meshgrid(s, w, indexing="ij")
        A = S * d2[0] + W * p2[0]
        B = S * d2[1] + W * p2[1]
        a, b = A.ravel(), B.ravel()
        H = self.h0 + self.step_height * self._k(a, b)
        V = a[:, None] * self.e1 + b[:, None] * self.e2 + H[:, None] * self.u + self.offset
        ns, nw = S.shape
        idx = np.arange(ns * nw).reshape(ns, nw)
        q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
        F = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        F[n @ self.u < 0] = F[n @ self.u < 0][:, ::-1]
        return V, F.astype(np.int64)


class SlopeTerrain(_Directional):
    """Flat before ``start``, then an incline of ``angle_degrees`` along ``direction``."""

    def __init__(self, angle_degrees: float = 10.0, **kw):
        super().__init__(**kw)
        self.slope = float(np.tan(np.deg2rad(angle_degrees)))

    def _h(self, a, b):
        return self.h0 + self.slope * np.maximum(self._s(a, b), 0.0)

    def _grad(self, a, b):
        g = np.where(self._s(a, b) > 0, self.slope, 0.0)
        return g * self.d2[0], g * self.d2[1]


class BumpsTerrain(Terrain):
    """Smooth bumps ``height + amplitude · sin(2πa/λ) sin(2πb/λ)``."""

    def __init__(self, amplitude: float = 0.05, wavelength: float = 1.0, height: float = 0.0, up: str = "+Y",
                 offset=(0.0, 0.0, 0.0)):
        super().__init__(up, offset)
        if wavelength <= 0:
            raise UsageError(f"bumps wavelength: expected > 0, got {wavelength}")
        self.amp = float(amplitude)
        self.k = 2 * np.pi / float(wavelength)
        self.h0 = float(height)

    def _h(self, a, b):
        return self.h0 + self.amp * np.sin(self.k * a) * np.sin(self.k * b)

    def _grad(self, a, b):
        return (self.amp * self.k * np.cos(self.k * a) * np.sin(self.k * b),
                self.amp * self.k * np.sin(self.k * a) * np.cos(self.k * b))


class MeshTerrain(Terrain):
    """A triangle-mesh terrain; queries cast rays down along −up and take the topmost hit.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    up : str
    offset : (3,) float
    cell : float, optional
        Size of the ground grid bucketing triangles (default: from the mean edge length).
    """

    def __init__(self, V, F, up: str = "+Y", offset=(0.0, 0.0, 0.0), cell: float | None = None, source=None):
        super().__init__(up, np.zeros(3))

        Vs, F = validate_mesh(V, F, source=source or "terrain", warn=False)
        V = Vs[0] + np.asarray(offset, float)
        self.V, self.F = V, F
        self.source = source or "terrain"
        A = np.stack([V @ self.e1, V @ self.e2], 1)
        self._A = A
        self._H = V @ self.u
        T = A[F]  # (m, 3, 2)
        self._lo = T.min(1)
        self._hi = T.max(1)
        if cell is None:
            ext = (self._hi - self._lo).max(1)
            cell = float(max(np.median(ext), 1e-12)) * 2.0
        self.cell = cell
        self._origin = A.min(0)
        i0 = np.floor((self._lo - self._origin) / cell).astype(np.int64)
        i1 = np.floor((self._hi - self._origin) / cell).astype(np.int64)
        self._dims = i1.max(0) + 1
        # bucket triangles into every cell their ground box touches
        nx = i1[:, 0] - i0[:, 0] + 1
        ny = i1[:, 1] - i0[:, 1] + 1
        cnt = nx * ny
        tri = np.repeat(np.arange(len(F)), cnt)
        local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        gx = i0[tri, 0] + local // ny[tri]
        gy = i0[tri, 1] + local % ny[tri]
        keys = gx * self._dims[1] + gy
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._tri = tri[order]
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        nn = np.linalg.norm(n, axis=1, keepdims=True)
        nn[nn == 0] = 1
        n = n / nn
        n[n @ self.u < 0] *= -1
        self._N = n

    @classmethod
    def from_obj(cls, path, up: str = "+Y", offset=(0.0, 0.0, 0.0)) -> "MeshTerrain":
        """Read an OBJ terrain with :func:`meshseq.io.load` (polygons are fanned into triangles)."""
        seq = load(path)
        return cls(seq.vertices[0], seq.faces, up=up, offset=offset, source=str(path))

    def cast(self, P) -> tuple[np.ndarray, np.ndarray]:
        """Topmost hit under each point: heights (k,) and face index (k,), -1 where the ray misses."""
        P = np.atleast_2d(np.asarray(P, float))
        q = np.stack([P @ self.e1, P @ self.e2], 1)
        k = len(q)
        best_h = np.full(k, -np.inf)
        best_f = np.full(k, -1, np.int64)
        cidx = np.floor((q - self._origin) / self.cell).astype(np.int64)
        inside = np.all((cidx >= 0) & (cidx < self._dims), axis=1)
        key = cidx[:, 0] * self._dims[1] + cidx[:, 1]
        lo = np.searchsorted(self._keys, key, "left")
        hi = np.searchsorted(self._keys, key, "right")
        cnt = np.where(inside, hi - lo, 0)
        if cnt.sum() == 0:
            return best_h, best_f
        qi = np.repeat(np.arange(k), cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ti = self._tri[np.repeat(lo, cnt) + offs]
        T = self._A[self.F[ti]]  # (c, 3, 2)
        x = q[qi]
        v0 = T[:, 1] - T[:, 0]
        v1 = T[:, 2] - T[:, 0]
        v2 = x - T[:, 0]
        den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
        ok = np.abs(den) > 1e-300
        den = np.where(ok, den, 1.0)
        l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
        l0 = 1 - l1 - l2
        eps = 1e-9
        hit = ok & (l0 >= -eps) & (l1 >= -eps) & (l2 >= -eps)
        Hf = self._H[self.F[ti]]
        h = l0 * Hf[:, 0] + l1 * Hf[:, 1] + l2 * Hf[:, 2]
        h = np.where(hit, h, -np.inf)
        order = np.lexsort((h, qi))  # last entry per query is the highest
        qs = qi[order]
        last = np.flatnonzero(np.r_[qs[1:] != qs[:-1], True])
        sel = order[last]
        good = np.isfinite(h[sel])
        best_h[qi[sel][good]] = h[sel][good]
        best_f[qi[sel][good]] = ti[sel][good]
        return best_h, best_f

    def _require(self, P):
        h, f = self.cast(P)
        miss = f < 0
        if np.any(miss):
            i = int(np.flatnonzero(miss)[0])
            p = np.atleast_2d(P)[i]
            raise ConstraintError(
                f"{self.source}: no terrain under point {np.round(p, 4).tolist()} "
                f"({int(miss.sum())} of {len(f)} queries miss); expected the terrain to cover the footprints"
            )
        return h, f

    def height(self, P) -> np.ndarray:
        return self._require(P)[0]

    def normal(self, P) -> np.ndarray:
        return self._N[self._require(P)[1]]

    def to_mesh(self, lo=None, hi=None, resolution: int = 64):
        return self.V.copy(), self.F.copy()


def make_terrain(spec=None, up: str = "+Y", base_dir=None, **params) -> Terrain:
    """Build a terrain from a :class:`~meshseq.advanced.schema.TerrainSpec` (or a kind name and parameters).

    Parameters
    ----------
    spec : TerrainSpec, dict or str, optional
        A spec model, a dict of its fields, or just a kind (``"stairs"``) with ``params``.
    up : str
    base_dir : path, optional
        Folder against which a relative OBJ ``file`` is resolved.
    """
    if spec is None or isinstance(spec, str):
        d = dict(params)
        if isinstance(spec, str):
            d["kind"] = spec
        spec = TerrainSpec(**d)
    elif isinstance(spec, dict):
        spec = TerrainSpec(**spec)
    common = dict(up=up, offset=spec.offset)
    if spec.kind == "plane":
        return PlaneTerrain(spec.height, **common)
    if spec.kind == "stairs":
        return StairsTerrain(spec.step_height, spec.step_depth, spec.steps, direction=spec.direction,
                             start=spec.start, height=spec.height, **common)
    if spec.kind == "slope":
        return SlopeTerrain(spec.angle_degrees, direction=spec.direction, start=spec.start, height=spec.height,
                            **common)
    if spec.kind == "bumps":
        return BumpsTerrain(spec.amplitude, spec.wavelength, spec.height, **common)
    path = Path(spec.file)
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    return MeshTerrain.from_obj(path, up=up, offset=spec.offset)
