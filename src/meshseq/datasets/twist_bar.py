"""A subdivided box bar twisting about its long axis (the paper's Fig. 3 "box", 1664 triangles)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..core.sequence import MeshSequence
from ._params import check_float, check_int

__all__ = ["twist_bar", "box_surface"]


@lru_cache(maxsize=8)
def _box_surface_cached(nx: int, ny: int, nz: int) -> tuple[np.ndarray, np.ndarray]:
    shape = (nx + 1, ny + 1, nz + 1)
    n_cells = np.array([nx, ny, nz])
    ijk = np.indices(shape).reshape(3, -1).T
    on_surface = np.any((ijk == 0) | (ijk == n_cells), axis=1)
    index = -np.ones(shape, np.int64)
    surf = ijk[on_surface]
    index[tuple(surf.T)] = np.arange(surf.shape[0])
    faces = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        u, v = np.meshgrid(np.arange(n_cells[b]), np.arange(n_cells[c]), indexing="ij")
        u, v = u.ravel(), v.ravel()
        for side in (0, n_cells[a]):

            def vid(du, dv):
                p = np.zeros((u.size, 3), np.int64)
                p[:, a] = side
                p[:, b] = u + du
                p[:, c] = v + dv
                return index[p[:, 0], p[:, 1], p[:, 2]]

            q00, q10, q11, q01 = vid(0, 0), vid(1, 0), vid(1, 1), vid(0, 1)
            # e_b x e_c = e_a: counter-clockwise seen from +a, outward on the far side
            tris = np.concatenate([np.stack([q00, q10, q11], 1), np.stack([q00, q11, q01], 1)])
            if side == 0:
                tris = tris[:, ::-1]
            faces.append(tris)
    F = np.ascontiguousarray(np.concatenate(faces))
    V = surf.astype(np.float64)
    V.setflags(write=False)
    F.setflags(write=False)
    return V, F


def box_surface(nx: int, ny: int, nz: int) -> tuple[np.ndarray, np.ndarray]:
    """The closed surface of an ``nx`` by ``ny`` by ``nz`` grid of unit cells, triangulated.

    Parameters
    ----------
    nx, ny, nz : int
        Cells along x, y and z (each >= 1).

    Returns
    -------
    V : (n, 3) float64
        Integer lattice positions in ``[0, nx] x [0, ny] x [0, nz]``.
    F : (m, 3) int64
        ``m = 4 (nx ny + ny nz + nz nx)`` triangles, oriented outward.

    Examples
    --------
    >>> V, F = box_surface(1, 1, 1)
    >>> V.shape, F.shape
    ((8, 3), (12, 3))
    """
    nx = check_int("box_surface", "nx", nx, lo=1)
    ny = check_int("box_surface", "ny", ny, lo=1)
    nz = check_int("box_surface", "nz", nz, lo=1)
    V, F = _box_surface_cached(nx, ny, nz)
    return V.copy(), F.copy()


def twist_bar(
    frames: int = 20,
    angle: float = 180.0,
    width: float = 1.0,
    length: float = 2.75,
    cross_divisions: int = 8,
    length_divisions: int = 22,
    fps: float = 30.0,
) -> MeshSequence:
    """A square bar standing on y=0 that twists progressively about its long (+Y) axis.

    Frame 0 is the untwisted bar; in frame ``t`` a point at height ``y`` is
    rotated about the bar's axis by ``angle * t / (frames - 1) * y / length``
    degrees, so the top ends ``angle`` degrees from the bottom.  This is the
    paper's Fig. 3 test: an edit of frame 0 has to follow the twist.

    Parameters
    ----------
    frames : int
        Number of frames (>= 1).
    angle : float
        Final twist of the top relative to the bottom, in degrees.
    width : float
        Side of the square cross-section (centred on x = z = 0).
    length : float
        Height of the bar (from y=0 to y=length).
    cross_divisions : int
        Cells along each side of the cross-section.
    length_divisions : int
        Cells along the bar.  The defaults (8, 22) give square cells and
        ``4 c^2 + 8 c l = 1664`` triangles, the paper's box.
    fps : float
        Frames per second.

    Returns
    -------
    MeshSequence
        Closed, one component, outward-oriented; ``groups``: ``bottom`` (the
        y=0 cap), ``top`` (the y=length cap), ``middle`` (the ring at mid
        height).

    Examples
    --------
    >>> seq = twist_bar()
    >>> seq.n_frames, seq.n_vertices, seq.n_faces
    (20, 834, 1664)
    """
    f = "twist_bar"
    frames = check_int(f, "frames", frames, lo=1)
    angle = check_float(f, "angle", angle, lo=-3600.0, hi=3600.0)
    width = check_float(f, "width", width, lo=0.0, lo_open=True)
    length = check_float(f, "length", length, lo=0.0, lo_open=True)
    c = check_int(f, "cross_divisions", cross_divisions, lo=1, hi=256)
    ld = check_int(f, "length_divisions", length_divisions, lo=1, hi=4096)
    fps = check_float(f, "fps", fps, lo=0.0, lo_open=True)

    L, F = _box_surface_cached(c, ld, c)
    V = np.empty_like(L)
    V[:, 0] = (L[:, 0] / c - 0.5) * width
    V[:, 1] = L[:, 1] / ld * length
    V[:, 2] = (L[:, 2] / c - 0.5) * width
    h = V[:, 1] / length
    time = np.arange(frames) / max(frames - 1, 1)
    theta = np.deg2rad(angle) * time[:, None] * h[None, :]  # (T, n)
    cos, sin = np.cos(theta), np.sin(theta)
    Vs = np.empty((frames, V.shape[0], 3))
    # rotation about +Y: x' = c x + s z, z' = -s x + c z
    Vs[:, :, 0] = cos * V[:, 0] + sin * V[:, 2]
    Vs[:, :, 1] = V[:, 1]
    Vs[:, :, 2] = -sin * V[:, 0] + cos * V[:, 2]
    Vs[0] = V
    groups = {
        "bottom": np.flatnonzero(L[:, 1] == 0),
        "top": np.flatnonzero(L[:, 1] == ld),
        "middle": np.flatnonzero(L[:, 1] == ld // 2),
    }
    return MeshSequence(Vs, F.copy(), fps=fps, name="twist_bar", groups=groups)
