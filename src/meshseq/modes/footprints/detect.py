"""Footprint detection (paper §4.1): the intervals where a handle stays planted.

A footprint is an inclusive frame interval ``[start, end]`` where the centroid
of a handle moves less than ``speed_threshold`` times the bounding-box diagonal
per frame, for at least ``min_frames`` frames.  Per frame the speed is the
smaller of the backward and forward steps, so the landing and lift-off frames
belong to the footprint.  Runs separated by at most ``merge_gap`` moving frames
are merged (a jittery contact stays one footprint).

Examples
--------
>>> import numpy as np
>>> c = np.zeros((12, 3)); c[4:8, 0] = [1, 2, 3, 4]; c[8:, 0] = 5
>>> still_intervals(c, diagonal=10.0, speed_threshold=0.01, min_frames=2)
[(0, 3), (8, 11)]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...core.errors import UsageError
from ..transforms import similarity_fit

__all__ = [
    "Footprint",
    "still_intervals",
    "handle_trajectory",
    "detect_footprints",
    "detect_all",
    "footprint_frames",
]


@dataclass
class Footprint:
    """One planted interval of a handle.

    Attributes
    ----------
    handle : str
    start, end : int
        Inclusive frame range.
    position : (3,) float64
        Mean handle centroid over the interval.
    rotation : (3, 3) float64
        Best-fit rotation of the handle from its shape at frame 0 to its mean
        shape over the interval.
    vertices : (k, 3) float64
        Planted handle vertex positions (the mean shape over the interval, made
        rigid: the frame-0 shape moved by ``rotation`` onto ``position``).
    """

    handle: str
    start: int
    end: int
    position: np.ndarray
    rotation: np.ndarray
    vertices: np.ndarray = field(repr=False, default=None)

    @property
    def frames(self) -> range:
        return range(self.start, self.end + 1)

    @property
    def n_frames(self) -> int:
        return self.end - self.start + 1

    def to_dict(self) -> dict:
        return {
            "handle": self.handle,
            "start": int(self.start),
            "end": int(self.end),
            "frames": int(self.n_frames),
            "position": [float(x) for x in self.position],
            "rotation": [[float(x) for x in row] for row in self.rotation],
        }


def still_intervals(c, diagonal: float, speed_threshold: float = 0.001, min_frames: int = 3,
                    merge_gap: int = 1) -> list[tuple[int, int]]:
    """Inclusive intervals where a trajectory is still.

    Parameters
    ----------
    c : (T, 3) float64
        Trajectory (a handle centroid per frame).
    diagonal : float
        Length scale; the threshold is relative to it.
    speed_threshold : float
        Maximum motion per frame, relative to ``diagonal``.
    min_frames : int
        Shortest interval kept.
    merge_gap : int
        Longest run of moving frames bridged between two still runs.

    Returns
    -------
    list of (start, end)
    """
    c = np.asarray(c, float)
    T = len(c)
    if T < 2:
        return [(0, 0)] if T == 1 and min_frames <= 1 else []
    step = np.linalg.norm(np.diff(c, axis=0), axis=1)
    back = np.concatenate([[np.inf], step])
    fwd = np.concatenate([step, [np.inf]])
    still = np.minimum(back, fwd) < speed_threshold * diagonal
    runs = _runs(still)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and a - merged[-1][1] - 1 <= merge_gap:
            # bridge only if the bridged frames stay close to the run (no step in between)
            if np.linalg.norm(c[a] - c[merged[-1][1]]) < speed_threshold * diagonal * (a - merged[-1][1]):
                merged[-1][1] = b
                continue
        merged.append([a, b])
    return [(a, b) for a, b in merged if b - a + 1 >= min_frames]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def handle_trajectory(Vs, ids, ref: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and best-fit rotation of a handle at every frame.

    Parameters
    ----------
    Vs : (T, n, 3) float64
    ids : (k,) int
        Handle vertices.
    ref : int
        Frame whose handle shape has rotation identity.

    Returns
    -------
    centroids : (T, 3) float64
    rotations : (T, 3, 3) float64
        Rotation taking the centred handle at ``ref`` onto the centred handle at each frame.
    """
    H = np.asarray(Vs, float)[:, np.asarray(ids, np.int64)]
    cen = H.mean(axis=1)
    X = H[ref] - cen[ref]
    Y = H - cen[:, None]
    S = np.einsum("tki,kj->tij", Y, X)
    U, _, Vt = np.linalg.svd(S)
    d = np.sign(np.linalg.det(U @ Vt))
    d[d == 0] = 1.0
    U = U.copy()
    U[:, :, 2] *= d[:, None]
    R = U @ Vt
    if len(ids) < 3:
        R[:] = np.eye(3)
    return cen, R


def _planted(H: np.ndarray, ref_shape: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rigid mean pose of handle samples ``H`` (k_frames, k, 3): centroid, rotation from ref, vertices."""
    M = H.mean(axis=0)
    if len(ref_shape) >= 3:
        _, R, t = similarity_fit(ref_shape, M, scale=False)
    else:
        R, t = np.eye(3), M.mean(0) - ref_shape.mean(0)
    V = ref_shape @ R.T + t
    return V.mean(axis=0), R, V


def detect_footprints(seq, ids, handle: str = "handle", speed_threshold: float = 0.001, min_frames: int = 3,
                      merge_gap: int = 1) -> list["Footprint"]:
    """Footprints of one handle of a sequence.

    Parameters
    ----------
    seq : MeshSequence
    ids : (k,) int
        Handle vertex indices.
    handle : str
        Name recorded in each footprint.
    speed_threshold, min_frames, merge_gap
        See :func:`still_intervals`.

    Returns
    -------
    list of Footprint
        In time order.
    """
    ids = np.asarray(ids, np.int64)
    if ids.ndim != 1 or ids.size == 0:
        raise UsageError(f"handle {handle!r}: expected a non-empty list of vertex indices")
    if ids.min() < 0 or ids.max() >= seq.n_vertices:
        raise UsageError(f"handle {handle!r}: vertex index out of range for {seq.n_vertices} vertices")
    Vs = seq.vertices
    cen, _ = handle_trajectory(Vs, ids)
    iv = still_intervals(cen, seq.diagonal, speed_threshold, min_frames, merge_gap)
    ref_shape = Vs[0, ids]
    out = []
    for a, b in iv:
        p, R, V = _planted(Vs[a:b + 1, ids], ref_shape)
        out.append(Footprint(handle, a, b, p, R, V))
    return out


def detect_all(seq, handles: dict, **params) -> dict[str, list[Footprint]]:
    """:func:`detect_footprints` for several named handles ``{name: ids}``."""
    return {name: detect_footprints(seq, ids, handle=name, **params) for name, ids in handles.items()}


def footprint_frames(footprints: dict[str, list[Footprint]]) -> list[int]:
    """Sorted frames covered by at least one footprint."""
    s = set()
    for fps in footprints.values():
        for fp in fps:
            s.update(fp.frames)
    return sorted(s)
