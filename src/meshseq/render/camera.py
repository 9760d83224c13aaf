"""Pure-numpy helpers of the renderer: a fixed camera framing a box, vertex normals, frame picking.

Nothing here needs a graphics context, so it is tested exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import UsageError

__all__ = ["CameraPose", "fit_camera", "union_bbox", "vertex_normals", "pick_frames", "parse_size", "video_size"]

#: vertical field of view of the camera, degrees
VIEW_ANGLE_DEG = 30.0
#: fraction of the frame kept free around the framed box
FRAME_MARGIN = 0.08


@dataclass(frozen=True)
class CameraPose:
    """A perspective camera.

    Attributes
    ----------
    position, focal_point, view_up : (3,) float64
    view_angle : float
        Vertical field of view in degrees.
    """

    position: np.ndarray
    focal_point: np.ndarray
    view_up: np.ndarray
    view_angle: float = VIEW_ANGLE_DEG


def union_bbox(seqs) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner, each ``(3,)``, over every frame of every sequence."""
    lows = [s.vertices.min(axis=(0, 1)) for s in seqs]
    highs = [s.vertices.max(axis=(0, 1)) for s in seqs]
    return np.min(lows, axis=0), np.max(highs, axis=0)


def fit_camera(lo, hi, aspect: float, view_angle: float = VIEW_ANGLE_DEG, margin: float = FRAME_MARGIN) -> CameraPose:
    """A camera, +Y up, that sees the whole box ``[lo, hi]`` from a raised three-quarter view.

    The camera looks across the box's longer horizontal side (so motion along
    it, a walk for instance, crosses the picture) from slightly above, and
    stands back just far enough for all eight corners to fit in the frame.

    Parameters
    ----------
    lo, hi : (3,) float
        Box corners.
    aspect : float
        Width / height of the picture.
    view_angle : float
        Vertical field of view in degrees.
    margin : float
        Fraction of the half-frame kept free on each side.

    Returns
    -------
    CameraPose

    Examples
    --------
    >>> cam = fit_camera([0, 0, 0], [4, 1, 1], aspect=4 / 3)
    >>> offset = cam.position - cam.focal_point
    >>> bool(offset[2] > abs(offset[0]) and offset[1] > 0)   # across x, from +z and above
    True
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    center = 0.5 * (lo + hi)
    ext = hi - lo
    diag = float(np.linalg.norm(ext)) or 1.0
    up = np.array([0.0, 1.0, 0.0])
    if ext[0] >= ext[2]:
        side, along = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    else:
        side, along = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    back = side + 0.35 * along + 0.4 * up          # from the focal point towards the camera
    back /= np.linalg.norm(back)
    fwd = -back
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, fwd)

    tan_v = np.tan(np.radians(view_angle) / 2) * (1.0 - margin)
    tan_h = tan_v * float(aspect)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    q = corners - center
    xr, yu, zf = q @ right, q @ cam_up, q @ fwd
    # a corner at depth (d + zf) must satisfy |xr| <= depth tan_h and |yu| <= depth tan_v
    need = np.maximum(np.abs(xr) / tan_h, np.abs(yu) / tan_v) - zf
    dist = max(float(need.max()), 1e-3 * diag)
    dist = max(dist, float(np.max(-zf)) + 1e-2 * diag)  # stay in front of every corner
    return CameraPose(center + back * dist, center, cam_up, float(view_angle))


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(n, 3)`` (zero for vertices in no face).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = np.zeros_like(V)
    for c in range(3):
        np.add.at(N, F[:, c], fn)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    np.divide(N, length, out=N, where=length > 0)
    return N


def pick_frames(n_frames: int, count: int | None = None, at=None, frames: str | None = None,
                frame: int | None = None) -> list[int]:
    """Which frames to render, as indices into the whole sequence.

    Parameters
    ----------
    n_frames : int
        Frames in the sequence.
    count : int, optional
        That many frames spread evenly over the range (first and last included).
    at : sequence of int, optional
        These frames (negative ones count from the end).
    frames : str, optional
        A range ``"a:b"`` or ``"a:b:s"`` (``b`` exclusive) to take frames from.
    frame : int, optional
        Just this frame.

    Raises
    ------
    UsageError
        Conflicting choices, an empty range, frames out of range or ``count < 1``.

    Examples
    --------
    >>> pick_frames(48, count=4)
    [0, 16, 31, 47]
    >>> pick_frames(48, frames="10:20", count=2)
    [10, 19]
    >>> pick_frames(10, at=[0, -1])
    [0, 9]
    """
    if frame is not None and (frames is not None or at is not None or count is not None):
        raise UsageError("--frame: use it alone, not with --frames, --at or --filmstrip")
    if at is not None and (frames is not None or count is not None):
        raise UsageError("--at: use it alone, not with --frames or --filmstrip")
    if frame is not None:
        at = [frame]
    if at is not None:
        out = []
        for k in at:
            k = int(k)
            if not -n_frames <= k < n_frames:
                raise UsageError(f"frame {k} out of range for {n_frames} frames (expected 0..{n_frames - 1})")
            out.append(k % n_frames)
        if not out:
            raise UsageError("--at: expected at least one frame, got none")
        return out
    idx = np.arange(n_frames)
    if frames is not None and str(frames).strip():
        parts = str(frames).split(":")
        try:
            if len(parts) == 1:
                idx = idx[[int(parts[0])]]
            elif len(parts) <= 3:
                idx = idx[slice(*[int(p) if p.strip() else None for p in parts])]
            else:
                raise ValueError
        except ValueError:
            raise UsageError(f"--frames: expected 'a:b' (e.g. 0:24), got {frames!r}") from None
        except IndexError:
            raise UsageError(f"--frames: {frames!r} is out of range for {n_frames} frames") from None
        if idx.size == 0:
            raise UsageError(f"--frames: {frames!r} selects no frame of {n_frames}")
    if count is not None:
        if int(count) < 1:
            raise UsageError(f"--filmstrip: expected a positive number of frames, got {count}")
        count = min(int(count), idx.size)
        pos = np.round(np.linspace(0, idx.size - 1, count)).astype(int) if count > 1 else np.array([0])
        idx = idx[pos]
    return [int(k) for k in idx]


def parse_size(text) -> tuple[int, int]:
    """``"640x480"`` to ``(640, 480)``; a pair passes through.

    Raises
    ------
    UsageError
        Not two positive integers, or a side larger than 8192.
    """
    if isinstance(text, (tuple, list)):
        parts = list(text)
    else:
        parts = str(text).lower().replace("*", "x").split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = (int(p) for p in parts)
    except (TypeError, ValueError):
        raise UsageError(f"--size: expected WIDTHxHEIGHT (e.g. 640x480), got {text!r}") from None
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise UsageError(f"--size: expected sides between 8 and 8192 pixels, got {w}x{h}")
    return w, h


def video_size(size: tuple[int, int], block: int = 16) -> tuple[int, int]:
    """Round a panel size up to multiples of ``block`` (MP4 encoders want frame sides divisible by 16).

    >>> video_size((650, 470))
    (656, 480)
    """
    w, h = size
    return max(block, -(-int(w) // block) * block), max(block, -(-int(h) // block) * block)
