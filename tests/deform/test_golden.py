"""Golden regression: energies and positions of a fixed small edit (recorded from this implementation;
a change here means the solver's numbers changed — check it is intended)."""

import numpy as np
import pytest

from meshhelpers import cylinder, twist_ends
from meshseq.deform import Deformer

GOLDEN_RTOL = 1e-8
GOLDEN = {
    "uniform": ([0.469503117523, 0.266752015472, 0.21684613435, 0.199471015836], 98.9454305729),
    "cotan": ([0.239957898339, 0.134288157517, 0.106308933431, 0.0962293129109], 99.3529151076),
}


@pytest.mark.parametrize("weights", sorted(GOLDEN))
def test_golden_twist(weights):
    V, F = cylinder()
    ids, tg = twist_ends(V, F)
    r = Deformer(V, F, ids, weights).solve(tg, iterations=4, tol=0)
    energies, abs_sum = GOLDEN[weights]
    assert np.allclose(r.energies, energies, rtol=GOLDEN_RTOL)
    assert np.abs(r.vertices).sum() == pytest.approx(abs_sum, rel=GOLDEN_RTOL)
