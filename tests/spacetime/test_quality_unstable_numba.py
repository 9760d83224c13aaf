"""unstable_faces: the numba pass against the numpy path and a per-triangle loop, on a noisy sequence where many
input triangles flip between nearby frames."""

import numpy as np
import pytest

from meshhelpers import icosphere
from meshseq.core.jit import HAVE_NUMBA
from meshseq.spacetime import quality as Q


def _noisy(rng, T=9):
    V, F = icosphere(2)
    Vs = V[None] + rng.normal(scale=0.08, size=(T,) + V.shape)  # strong noise: slivers flip
    return Vs, F


def _loop(Vs, F, frames, window):
    def normal(V, f):
        a, b, c = V[F[f]]
        return np.cross(b - a, c - a)
    out = np.zeros((len(frames), len(F)), bool)
    for r, t in enumerate(frames):
        for f in range(len(F)):
            for d in range(1, window + 1):
                for u in (t - d, t + d):
                    if 0 <= u < len(Vs) and normal(Vs[t], f) @ normal(Vs[u], f) < 0:
                        out[r, f] = True
    return out


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_unstable_faces_numba_numpy_and_loop_agree(rng, monkeypatch):
    Vs, F = _noisy(rng)
    frames = [0, 3, 4, 8]
    fast = Q.unstable_faces(Vs, F, frames)
    monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    slow = Q.unstable_faces(Vs, F, frames)
    ref = _loop(Vs, F, frames, Q.UNSTABLE_WINDOW)
    assert 0 < ref.sum() < ref.size  # some flip, not all
    assert np.array_equal(fast, ref) and np.array_equal(slow, ref)
