"""Rotations: per-vertex rotation fitting (numba + numpy paths).

Quaternion helpers live in :mod:`meshseq.rotations.quaternion` (import it directly).
"""

from .fit import fit_rotations, use_numba

__all__ = ["fit_rotations", "use_numba"]
