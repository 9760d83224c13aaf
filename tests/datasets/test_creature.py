"""The walker's rest shape and skin weights (internal layer of meshseq.datasets.walker)."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.datasets import walker
from meshseq.datasets._creature import _fillet_path, _smooth_partition, creature

#: float64 rounding of sums of a few terms
ROUND = 1e-12


def test_smooth_partition_sums_to_one_and_is_exact_away_from_bounds():
    x = np.linspace(-1, 3, 401)
    W = _smooth_partition(x, [0.0, 1.0, 2.0], [0.1, 0.2, 0.1])
    assert W.shape == (401, 4)
    assert np.all(W >= 0)
    assert np.abs(W.sum(1) - 1).max() < ROUND
    far = (np.abs(x - 0) > 0.1) & (np.abs(x - 1) > 0.2) & (np.abs(x - 2) > 0.1)
    assert np.all(np.sort(W[far], axis=1)[:, -1] == 1.0)


def test_fillet_path_is_smooth_and_passes_the_ends():
    Q = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]])
    P, T, uc = _fillet_path(Q, [0.3, 0.3])
    assert np.allclose(P[0], Q[0]) and np.allclose(P[-1], Q[-1])
    assert np.allclose(np.linalg.norm(T, axis=1), 1)
    # tangent changes by small steps only (no kinks) and positions step like the tangents say
    assert np.max(np.linalg.norm(np.diff(T, axis=0), axis=1)) < 0.05
    steps = np.diff(P, axis=0)
    assert np.max(np.linalg.norm(steps, axis=1)) < 0.01
    assert len(uc) == 2 and 0 < uc[0] < uc[1]


@pytest.mark.parametrize("legs", [2, 4, 6])
def test_weights_are_a_partition_and_soles_are_one_hot(legs):
    cr = creature(legs, 1.0)
    W = cr.W
    assert np.all(W >= 0)
    assert np.abs(W.sum(1) - 1).max() < ROUND
    for leg in cr.legs:
        foot = leg.bones[2]
        assert np.all(W[leg.sole, foot] == 1.0)
        assert np.all(np.count_nonzero(W[leg.sole], axis=1) == 1)
        assert np.all(cr.V[leg.sole, 1] == 0.0)


def test_rest_arrays_are_read_only():
    cr = creature(4, 1.0)
    with pytest.raises(ValueError):
        cr.V[0, 0] = 1.0


@pytest.mark.parametrize("legs", [2, 4])
def test_rigid_parts_move_rigidly(legs):
    # vertices skinned 100 % to one bone keep their mutual distances in every frame
    cr = creature(legs, 0.5)
    seq = walker(legs=legs, frames=30, resolution=0.5)
    Vs = seq.vertices
    for b, name in enumerate(cr.bones):
        ids = np.flatnonzero(cr.W[:, b] == 1.0)
        if ids.size < 4:
            continue
        ids = ids[:: max(1, ids.size // 40)]
        P = Vs[:, ids]
        d0 = np.linalg.norm(P[0][:, None] - P[0][None], axis=2)
        dt = np.linalg.norm(P[:, :, None] - P[:, None], axis=3)
        assert d0.max() > 0
        assert np.abs(dt - d0).max() < 1e-9, name


def test_knees_bend():
    # a thigh vertex and a shin vertex, each rigid with its bone: their distance changes as the
    # IK bends the knee
    cr = creature(4, 0.5)
    seq = walker(frames=40, resolution=0.5)
    for leg in cr.legs:
        thigh = np.flatnonzero(cr.W[:, leg.bones[0]] == 1.0)
        shin = np.flatnonzero(cr.W[:, leg.bones[1]] == 1.0)
        assert thigh.size and shin.size
        a, b = thigh[0], shin[0]
        d = np.linalg.norm(seq.vertices[:, a] - seq.vertices[:, b], axis=1)
        assert np.ptp(d) > 1e-3  # the knee does bend
