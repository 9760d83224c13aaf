"""The root frames of a sequence (§4.4's hierarchy root), as every :class:`~meshseq.spacetime.Editor` fits them.

They depend on the sequence alone, so front ends that build several editors of one sequence (the
studio builds one per handle set) compute them once with :func:`sequence_root_frames` and give them
to each editor (``Editor(..., root_frames=(A, b))``).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import UsageError
from .rigid import root_frames

__all__ = ["ROOT_FIT_POINTS", "root_stride", "sequence_root_frames", "check_root_frames"]

#: the root-frame fit samples about this many vertices (every ``root_stride(n)``-th one)
ROOT_FIT_POINTS = 2000


def root_stride(n_vertices: int) -> int:
    """Every how many vertices the root-frame fit of an ``n_vertices`` mesh samples."""
    return max(1, int(n_vertices) // ROOT_FIT_POINTS)


def sequence_root_frames(Vs) -> tuple[np.ndarray, np.ndarray]:
    """The root frames an :class:`~meshseq.spacetime.Editor` of ``Vs`` propagates with.

    Parameters
    ----------
    Vs : (T, n, 3) float64
        The sequence's vertices (``MeshSequence.vertices``).

    Returns
    -------
    A : (T, 3, 3) float64
    b : (T, 3) float64
        ``Vs[t] ≈ Vs[0] @ A[t].T + b[t]`` (:func:`.rigid.root_frames` on every :func:`root_stride`-th vertex).
    """
    Vs = np.asarray(Vs)
    return root_frames(Vs, stride=root_stride(Vs.shape[1]))


def check_root_frames(value, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` given to an editor: arrays of shapes ``(T, 3, 3)`` and ``(T, 3)``, finite, float64."""
    try:
        A, b = value
        A, b = np.asarray(A, np.float64), np.asarray(b, np.float64)
    except (TypeError, ValueError):
        raise UsageError(f"root_frames: expected (A, b) from sequence_root_frames, got {type(value).__name__}") from None
    if A.shape != (n_frames, 3, 3) or b.shape != (n_frames, 3) or not (np.isfinite(A).all() and np.isfinite(b).all()):
        raise UsageError(f"root_frames: expected finite arrays of shapes ({n_frames}, 3, 3) and ({n_frames}, 3), "
                         f"got {A.shape} and {b.shape}")
    return A, b
