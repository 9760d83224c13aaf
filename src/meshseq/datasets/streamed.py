"""Big synthetic sequences made one chunk of frames at a time (benchmarks and tests of scale).

:func:`open_example` gives a built-in sequence as a :class:`~meshseq.streaming.LazySequence`,
optionally refined by ``subdivide`` rounds of midpoint subdivision (each triangle into four, so
vertices grow about 4x per round).  The walker is streamed in time too: its rig (a dozen
numbers per bone and frame) is computed for every frame, its positions only for the frames a
reader asks for, so ``meshseq example walker --subdivide 3 --frames 2000 -o big.zarr`` writes a
433k-vertex, 2,000-frame sequence while holding one chunk.  The other built-ins are generated
whole at their own size and only the subdivision is streamed.

Subdivided positions are midpoints of the parents' positions in every frame, so the walker's
soles stay flat, on y = 0 and bit-for-bit stationary in stance; a group holds the new vertices
whose two parents are in it.

>>> lazy = open_example("walker", subdivide=1, frames=4)
>>> lazy.n_vertices, lazy.n_faces, lazy.read(1, 3).shape
(27090, 54176, (2, 27090, 3))
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.errors import UsageError
from ..core.lazy import ArrayFrames, LazySequence, chunk_frames_for
from ._registry import load, names
from ._registry import params as defaults
from .walker import _check, _rig, skin

__all__ = ["midpoint_subdivision", "open_example", "SubdividedFrames", "MAX_SUBDIVIDE"]

#: most rounds of subdivision accepted (the 6.8k-vertex walker at 5 rounds is 6.9M vertices)
MAX_SUBDIVIDE = 5


def midpoint_subdivision(F: np.ndarray, n: int, rounds: int = 1):
    """Split every triangle into four ``rounds`` times.

    Returns
    -------
    S : (n_new, n) csr float64
        New positions ``= S @ old positions``: old vertices kept, one vertex at each edge's midpoint.
    F_new : (4**rounds * m, 3) int64
        Triangles, oriented as their parents.
    """
    S = sp.identity(n, format="csr")
    F = np.asarray(F, np.int64)
    for _ in range(int(rounds)):
        E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        Es = np.sort(E, axis=1)
        uniq, inv = np.unique(Es, axis=0, return_inverse=True)
        inv = inv.ravel()
        m, k = F.shape[0], uniq.shape[0]
        mid = n + inv.reshape(3, m)  # vertex at edge (0,1), (1,2), (2,0) of each face
        a, b, c = F[:, 0], F[:, 1], F[:, 2]
        ab, bc, ca = mid
        F = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                            np.stack([ab, bc, ca], 1)])
        rows = np.concatenate([np.arange(n), np.repeat(np.arange(n, n + k), 2)])
        cols = np.concatenate([np.arange(n), uniq.ravel()])
        vals = np.concatenate([np.ones(n), np.full(2 * k, 0.5)])
        level = sp.csr_matrix((vals, (rows, cols)), shape=(n + k, n))
        S = level @ S
        n = n + k
    return S.tocsr(), F


def _subdivide_groups(groups: dict, S) -> dict:
    """A new vertex is in a group when every parent (nonzero column of its row) is in it."""
    out = {}
    S = S.tocsr()
    parents = np.diff(S.indptr)
    for name, ids in groups.items():
        inside = np.zeros(S.shape[1])
        inside[ids] = 1.0
        count = (S != 0).astype(np.float64) @ inside
        out[name] = np.flatnonzero(count == parents).astype(np.int64)
    return out


class SubdividedFrames:
    """Frame source: another source's frames mapped through a subdivision matrix ``S``, chunk by chunk."""

    def __init__(self, base, S):
        self.base, self.S = base, S.tocsr()
        self.n_frames, self.n_vertices = base.n_frames, int(S.shape[0])
        self.dtype = np.dtype(np.float64)
        self.chunk_frames = chunk_frames_for(self.n_vertices, 4)

    def read(self, a: int, b: int) -> np.ndarray:
        V = np.asarray(self.base.read(a, b), np.float64)
        T, n0 = V.shape[0], V.shape[1]
        # (n, n0) @ (n0, 3T): one sparse product for the whole chunk
        out = self.S @ V.transpose(1, 0, 2).reshape(n0, 3 * T)
        return np.ascontiguousarray(out.reshape(self.n_vertices, T, 3).transpose(1, 0, 2))


class _WalkerFrames:
    """Frame source of the walker: positions of a range skinned from the precomputed rig."""

    def __init__(self, cr, X, frames: int):
        self.cr, self.X = cr, X
        self.n_frames, self.n_vertices = int(frames), int(cr.V.shape[0])
        self.dtype = np.dtype(np.float64)
        self.chunk_frames = chunk_frames_for(self.n_vertices, 4)

    def read(self, a: int, b: int) -> np.ndarray:
        return skin(self.cr, self.X, a, b)


def open_example(name: str, subdivide: int = 0, **params) -> LazySequence:
    """A built-in sequence as a :class:`~meshseq.streaming.LazySequence`, ``subdivide`` rounds finer.

    Parameters
    ----------
    name : {"walker", "twist_bar", "cloth"}
    subdivide : int
        Rounds of midpoint subdivision, 0..``MAX_SUBDIVIDE``.
    **params
        The generator's parameters (``frames=``, ``resolution=`` ...); see :func:`meshseq.datasets.params`.

    Raises
    ------
    UsageError
        An unknown name or parameter, or ``subdivide`` out of range.
    """
    if name not in names():
        raise UsageError(f"example: unknown sequence {name!r} (expected one of {', '.join(names())})")
    try:
        K = int(subdivide)
    except (TypeError, ValueError):
        raise UsageError(f"--subdivide: expected a whole number 0..{MAX_SUBDIVIDE}, got {subdivide!r}") from None
    if not 0 <= K <= MAX_SUBDIVIDE or K != subdivide:
        raise UsageError(f"--subdivide: expected a whole number 0..{MAX_SUBDIVIDE}, got {subdivide!r}")
    if name == "walker":
        unknown = sorted(set(params) - set(defaults("walker")))
        if unknown:
            raise UsageError(f"walker: unknown parameter(s) {', '.join(unknown)}; expected {', '.join(defaults('walker'))}")
        kw = defaults("walker") | params
        args = _check(*(kw[k] for k in ("frames", "speed", "stride", "legs", "fps", "resolution", "lift", "bob")))
        cr, X = _rig(*args)
        source, F, groups, fps = _WalkerFrames(cr, X, args[0]), cr.F.copy(), cr.groups, args[4]
        extra = {}
    else:
        seq = load(name, **params)
        source, F, groups, fps = ArrayFrames(seq.vertices), seq.faces, seq.groups, seq.fps
        extra = dict(up=seq.up, meters_per_unit=seq.meters_per_unit, start_frame=seq.start_frame)
    if K:
        S, F = midpoint_subdivision(F, source.n_vertices, K)
        groups = _subdivide_groups(groups, S)
        source = SubdividedFrames(source, S)
    label = name if not K else f"{name}_sub{K}"
    return LazySequence(source, F, fps=fps, name=label, groups={k: v.copy() for k, v in groups.items()},
                        check_finite=False, **extra)
