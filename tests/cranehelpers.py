"""The crane's (Vlasic et al. 2008, ../shared/data/crane) two soles as handles, for the modes' real-data tests.

``from cranehelpers import crane_soles`` (``tests/`` is on ``sys.path``; the benchmarks add it too).
"""

from __future__ import annotations

import numpy as np


def crane_soles(seq) -> dict:
    """``{"left": ids, "right": ids}``: the lowest 3 % (in height) of frame 0, split across the larger
    ground-plane principal direction of those vertices."""
    y = seq.vertices[0, :, 1]
    low = np.flatnonzero(y < y.min() + 0.03 * (y.max() - y.min()))
    P = seq.vertices[0, low][:, [0, 2]]
    P = P - P.mean(0)
    axis = np.linalg.svd(P, full_matrices=False)[2][0]
    side = P @ axis > 0
    return {"left": low[side], "right": low[~side]}
