"""Where a keyframe's ALS starts (paper §3.2): the linear solution, or the subspace one on a control mesh.

Functions of arrays; the :class:`~.editor.Editor` keeps the caches they are handed (the frame-0 control
mesh carried to every keyframe, cages fitted to a keyframe, one subspace :class:`~meshseq.deform.Deformer`
per keyframe) and drops them when the handles or the options they depend on change.

* :func:`cage_outside` / :func:`keyframe_cage`: is the transferred control mesh still around the
  keyframe (every sampled vertex of winding number > 1/2)?  If not, a cage fitted to the keyframe;
* :func:`start_solutions`: the one-shot solution of every keyframe of a chunk for a method, with the
  start each one used (a broken cage, mean value coordinates out of range or no subspace solver fall
  back to the linear start; ALS converges from either).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..geometry.control import INSIDE_WINDING
from ..geometry.mvc import winding_numbers
from .keyframes import SUBSPACE_INIT_MAX_KEYFRAMES

__all__ = ["CAGE_CHECK_POINTS", "MVC_WEIGHT_LIMIT", "cage_outside", "keyframe_cage", "start_solutions"]

#: fine vertices (at most, every k-th one) tested for enclosure in a transferred control mesh
CAGE_CHECK_POINTS = 2000
#: mean value coordinates beyond [-limit, 1 + limit] mean a broken cage: the keyframe starts linear
MVC_WEIGHT_LIMIT = 4.0


def cage_outside(V: np.ndarray, cage) -> float:
    """Fraction of the sampled vertices of ``V`` (every k-th, about :data:`CAGE_CHECK_POINTS`) that the
    closed cage ``(Vc, Fc)`` does not enclose (winding number at most ``INSIDE_WINDING``); 1 for no cage."""
    if cage is None:
        return 1.0
    step = max(1, V.shape[0] // CAGE_CHECK_POINTS)
    w = winding_numbers(V[::step], cage[0], cage[1])
    return float(np.mean(w <= INSIDE_WINDING))


def keyframe_cage(V: np.ndarray, frame: int, transferred, fit: Callable[[], tuple]):
    """``(control mesh, label)`` of a keyframe: ``transferred`` (the frame-0 cage carried to it) when it
    encloses ``V``, else ``fit()`` (a cage fitted to the keyframe itself), labelled with the reason."""
    outside = cage_outside(V, transferred)
    if outside == 0.0:
        return transferred, "subspace (transferred control mesh)" if frame else "subspace (control mesh)"
    return fit(), (f"subspace (control mesh fitted to the keyframe: {100 * outside:.1f} % of "
                   "the vertices were outside the transferred one)")


def _check_weights(d) -> None:
    lo, hi = float(d._subspace.W.min()), float(d._subspace.W.max())
    if lo < -MVC_WEIGHT_LIMIT or hi > 1.0 + MVC_WEIGHT_LIMIT:
        raise ArithmeticError(f"mean value coordinates in [{lo:.3g}, {hi:.3g}], beyond "
                              f"[-{MVC_WEIGHT_LIMIT:g}, {1 + MVC_WEIGHT_LIMIT:g}]")


def start_solutions(system, Vk: np.ndarray, frames, cons: list, method: str, deformer: Callable,
                    n_keyframes: int, keyframe_method: str = "als"):
    """One-shot solutions of keyframes ``frames`` (rest shapes ``Vk (B, n, 3)``, constraints ``cons``).

    Parameters
    ----------
    system : FrameSystem
    method : {"linear", "subspace", "two_pass"}
        ``subspace`` with ``keyframe_method="als"`` and more than :data:`SUBSPACE_INIT_MAX_KEYFRAMES`
        keyframes (``n_keyframes``) starts linear.
    deformer : callable
        ``deformer(frame)`` -> the keyframe's subspace :class:`~meshseq.deform.Deformer` (with ``.start``,
        the label of its cage); the caller caches them.

    Returns
    -------
    U : (B, n, 3)
    R : (B, n, 3, 3) or None
        None for the linear start (its rotations are fitted where needed).
    starts : dict of str to str
        Keyframe -> the start it used.
    fallback : str or None
        The last reason a keyframe fell back to the linear start.
    """
    many = method == "subspace" and keyframe_method == "als" and n_keyframes > SUBSPACE_INIT_MAX_KEYFRAMES
    if method == "linear" or many:
        label = "linear" + (f" (more than {SUBSPACE_INIT_MAX_KEYFRAMES} keyframes)" if many else "")
        return system.solve(Vk, None, np.stack([c.Uc for c in cons])), None, {str(int(f)): label for f in frames}, None
    U = np.empty_like(Vk)
    R = np.empty(Vk.shape + (3,))
    starts, fallback = {}, None
    for b, f in enumerate(frames):
        try:
            d = deformer(f)
            if method == "two_pass":
                U[b], R[b] = d.two_pass(cons[b].Uc)
                starts[str(int(f))] = "two_pass"
                continue
            U[b], R[b] = d.subspace(cons[b].Uc)
            _check_weights(d)
            starts[str(int(f))] = d.start
        except (ImportError, RuntimeError, ValueError, ArithmeticError) as e:
            # no subspace solver here, no control mesh for this shape (e.g. a flat sheet) or a broken
            # one: start from the linear solution instead (ALS converges from either)
            fallback = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:200]
            starts[str(int(f))] = f"linear (fallback: {fallback})"
            U[b] = system.solve(Vk[b : b + 1], None, cons[b].Uc[None])[0]
            R[b] = system.rotations(Vk[b : b + 1], U[b : b + 1])[0]
    return U, R, starts, fallback
