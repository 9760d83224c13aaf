"""Warm-up: the solver's compiled kernels loaded (numba) before the first real solve needs them.

numba compiles a kernel on its first call (or loads it from its on-disk cache, ``cache=True``), which
takes seconds the first time in a process whatever the mesh size.  An interactive front end calls
:func:`warm_up` while the user is still choosing handles, so the first drag does not pay for it.
"""

from __future__ import annotations

import time

import numpy as np

from ..core.sequence import MeshSequence
from .editor import Editor
from .handles import HandleTarget
from .options import EditorOptions

__all__ = ["warm_up", "tiny_sequence"]


def tiny_sequence(frames: int = 3, nx: int = 6, ny: int = 3) -> MeshSequence:
    """A small bent strip (``nx * ny`` vertices) swaying over ``frames`` frames: what :func:`warm_up` edits."""
    x, y = np.meshgrid(np.arange(float(nx)), np.arange(float(ny)))
    V = np.c_[x.ravel(), y.ravel(), 0.1 * (x.ravel() - nx / 2) ** 2]
    F = [[r * nx + c, r * nx + c + 1, (r + 1) * nx + c + 1] for r in range(ny - 1) for c in range(nx - 1)]
    F += [[r * nx + c, (r + 1) * nx + c + 1, (r + 1) * nx + c] for r in range(ny - 1) for c in range(nx - 1)]
    Vs = np.stack([V + [0.0, 0.0, 0.2 * np.sin(t)] * (V[:, :1] / nx) for t in range(frames)])
    return MeshSequence(Vs, np.asarray(F, np.int64), name="warm-up")


def warm_up(options: EditorOptions | None = None, propagate: bool = True) -> dict[str, float]:
    """Run a keyframe solve and (``propagate``) a propagation with its report on :func:`tiny_sequence`.

    Every numba kernel those steps call is compiled or loaded from numba's cache, so a later edit of a
    real sequence starts computing at once.  Without numba (or with ``MESHSEQ_NO_NUMBA=1``) it only
    costs a few milliseconds.

    Parameters
    ----------
    options : EditorOptions, optional
        The options the real edit will use (weights, keyframe method, ...): their kernels are the ones
        warmed.  ``control_mesh`` is ignored (the tiny strip has its own).
    propagate : bool
        Also propagate (the reconstruction and quality kernels), not only solve a keyframe.

    Returns
    -------
    dict
        Seconds spent: ``{"keyframe": s, "propagate": s}`` (``propagate`` 0.0 when not run).

    Examples
    --------
    >>> sorted(warm_up(propagate=False))
    ['keyframe', 'propagate']
    """
    opts = (options or EditorOptions()).replace(control_mesh=None)
    seq = tiny_sequence()
    nx = 6
    ed = Editor(seq, {"fixed": [0, nx, 2 * nx], "tip": [nx - 1, 2 * nx - 1, 3 * nx - 1]}, options=opts)
    t0 = time.perf_counter()
    ed.set_keyframe(1, {"tip": HandleTarget(translate=[0.0, 0.0, 0.3])})
    ed.solve_keyframe(1, iterations=2)
    t1 = time.perf_counter()
    if propagate:
        ed.propagate()
    return {"keyframe": t1 - t0, "propagate": time.perf_counter() - t1 if propagate else 0.0}
