"""A flag on a pole waving in the wind: travelling waves plus fine wrinkles, nearly inextensible.

Construction.  The flag is an ``nu x nv`` grid over ``u`` in [0, width] (away
from the pole) and ``v`` in [0, height] (along the pole, +Y).  Each horizontal
row is a curve integrated from the pole with unit speed: the segment between
columns ``i`` and ``i + 1`` has direction ``(cos phi, 0, sin phi)`` at the
heading ``phi(u, v, t)``, so every edge along ``u`` keeps its rest length
exactly.  ``phi`` is a sum of travelling waves (a main wave whose amplitude
grows away from the pole, a slower diagonal wave and short, small "wrinkle"
waves).  Rows only differ through the slow variation of ``phi`` with ``v``,
so the edges along the pole direction stretch by second order only (measure
with :func:`edge_strain` against :func:`flat_grid`; figures in docs/datasets.md).
"""

from __future__ import annotations

import numpy as np

from ..core.sequence import MeshSequence
from ._params import check_float, check_int

__all__ = ["cloth", "grid_faces", "flat_grid", "edge_strain"]


def grid_faces(nu: int, nv: int) -> np.ndarray:
    """Triangles of an ``nu x nv``-cell grid whose vertex ``(i, j)`` has index ``i * (nv + 1) + j``.

    Returns
    -------
    F : (2 nu nv, 3) int64
        Oriented so the normal is ``e_u x e_v`` (+Z for a grid in the xy-plane
        with ``u`` along x and ``v`` along y).
    """
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * (nv + 1) + j
    b = (i + 1) * (nv + 1) + j
    c = (i + 1) * (nv + 1) + j + 1
    d = i * (nv + 1) + j + 1
    # alternate the diagonal so the grid has no preferred shear direction
    flip = (i + j) % 2 == 1
    t1 = np.where(flip[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
    t2 = np.where(flip[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))
    return np.ascontiguousarray(np.concatenate([t1, t2]).astype(np.int64))


def flat_grid(width: float, height: float, u_divisions: int, v_divisions: int) -> np.ndarray:
    """The flag's rest shape: the flat grid in the xy-plane, vertex ``(i, j)`` at ``(i du, j dv, 0)``.

    Returns
    -------
    V : ((nu + 1) (nv + 1), 3) float64
    """
    i, j = np.meshgrid(np.arange(u_divisions + 1), np.arange(v_divisions + 1), indexing="ij")
    V = np.zeros((i.size, 3))
    V[:, 0] = i.ravel() * (width / u_divisions)
    V[:, 1] = j.ravel() * (height / v_divisions)
    return V


def edge_strain(Vs: np.ndarray, F: np.ndarray, V_rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relative edge-length change of every frame against a rest shape.

    Parameters
    ----------
    Vs : (T, n, 3) float64
    F : (m, 3) int64
    V_rest : (n, 3) float64

    Returns
    -------
    E : (e, 2) int64
        The unique edges (sorted pairs).
    strain : (T, e) float64
        ``|e_t| / |e_rest| - 1`` (signed: positive is stretch).
    """
    E = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    rest = np.linalg.norm(V_rest[E[:, 1]] - V_rest[E[:, 0]], axis=1)
    lengths = np.linalg.norm(Vs[:, E[:, 1]] - Vs[:, E[:, 0]], axis=2)
    return E, lengths / rest - 1.0


def cloth(
    frames: int = 87,
    width: float = 1.5,
    height: float = 1.0,
    u_divisions: int = 50,
    v_divisions: int = 50,
    wave_amplitude: float = 0.55,
    wavelength: float = 0.75,
    wave_speed: float = 1.4,
    wrinkle_amplitude: float = 0.22,
    wrinkle_wavelength: float = 0.2,
    fps: float = 30.0,
) -> MeshSequence:
    """A rectangular flag attached to a vertical pole (x = z = 0), waving in a wind blowing along +X.

    Parameters
    ----------
    frames : int
        Number of frames (>= 1); the paper's cloth has 87.
    width : float
        Flag length away from the pole (along +X at rest).
    height : float
        Flag height along the pole; the flag spans y in [0, height].
    u_divisions, v_divisions : int
        Grid cells away from the pole and along it; the defaults give
        ``2 * 50 * 50 = 5000`` triangles, the paper's cloth.
    wave_amplitude : float
        Peak heading angle (radians) of the main travelling wave at the free
        edge; it falls to a quarter at the pole.
    wavelength : float
        Wavelength of the main wave along the flag.
    wave_speed : float
        Speed (length units per second) at which the waves travel away from
        the pole.
    wrinkle_amplitude : float
        Peak heading angle (radians) of the fine wrinkles (short travelling
        folds); 0 turns them off.
    wrinkle_wavelength : float
        Wavelength of the wrinkles (keep it >= ~5 grid cells).
    fps : float
        Frames per second.

    Returns
    -------
    MeshSequence
        Open grid, one component, one boundary loop.  Vertex ``(i, j)``
        (``i`` away from the pole, ``j`` up) has index ``i * (v_divisions + 1) + j``.
        ``groups``: ``pole`` (the attached column, fixed in every frame),
        ``free_edge`` (the far column), ``corner_top`` and ``corner_bottom``
        (the free corners).

    Examples
    --------
    >>> seq = cloth()
    >>> seq.n_frames, seq.n_faces, seq.n_boundary_loops
    (87, 5000, 1)
    """
    f = "cloth"
    frames = check_int(f, "frames", frames, lo=1)
    width = check_float(f, "width", width, lo=0.0, lo_open=True)
    height = check_float(f, "height", height, lo=0.0, lo_open=True)
    nu = check_int(f, "u_divisions", u_divisions, lo=1, hi=4096)
    nv = check_int(f, "v_divisions", v_divisions, lo=1, hi=4096)
    amp = check_float(f, "wave_amplitude", wave_amplitude, lo=0.0, hi=1.2)
    lam = check_float(f, "wavelength", wavelength, lo=0.0, lo_open=True)
    speed = check_float(f, "wave_speed", wave_speed, lo=0.0)
    wamp = check_float(f, "wrinkle_amplitude", wrinkle_amplitude, lo=0.0, hi=0.6)
    wlam = check_float(f, "wrinkle_wavelength", wrinkle_wavelength, lo=0.0, lo_open=True)
    fps = check_float(f, "fps", fps, lo=0.0, lo_open=True)

    du = width / nu
    u_mid = (np.arange(nu) + 0.5) * du  # segment midpoints along a row
    v = np.arange(nv + 1) / nv * height
    t = np.arange(frames) / fps
    U = u_mid[None, :, None]
    Vv = v[None, None, :] / height
    T = t[:, None, None]
    k = 2 * np.pi / lam
    kw = 2 * np.pi / wlam
    ramp = 0.25 + 0.75 * (U / width)
    # main wave, tilted slightly so its crests are not parallel to the pole
    phi = amp * ramp * np.sin(k * (U - speed * T) + 0.9 * Vv)
    # a slower, longer second wave travelling diagonally
    phi = phi + 0.35 * amp * ramp * np.sin(0.55 * k * (U - 0.7 * speed * T) - 1.7 * Vv + 1.3)
    # fine wrinkles: short folds, strongest towards the free edge and the top and bottom hems
    hem = 0.7 + 0.3 * np.cos(2 * np.pi * Vv) ** 2
    phi = phi + wamp * (U / width) * hem * np.sin(kw * (U - 1.3 * speed * T) + 1.2 * Vv)
    # slow sway of the whole flag around the wind direction
    phi = phi + 0.12 * np.sin(2 * np.pi * 0.23 * T + 0.4)
    seg = np.stack([np.cos(phi), np.zeros_like(phi), np.sin(phi)], axis=-1) * du  # (T, nu, nv+1, 3)
    P = np.zeros((frames, nu + 1, nv + 1, 3))
    np.cumsum(seg, axis=1, out=P[:, 1:])
    P[..., 1] = v[None, None, :]
    Vs = P.reshape(frames, (nu + 1) * (nv + 1), 3)
    ids = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    groups = {
        "pole": ids[0],
        "free_edge": ids[nu],
        "corner_top": ids[nu, nv:],
        "corner_bottom": ids[nu, :1],
    }
    seq = MeshSequence(Vs, grid_faces(nu, nv), fps=fps, name="cloth", groups=groups)
    return seq
