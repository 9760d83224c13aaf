"""Small sequences for the spacetime tests."""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.rotations.quaternion import quat_wxyz_to_matrix
from meshseq.sequence import MeshSequence


@pytest.fixture(scope="session")
def bar():
    """The Fig. 3 bar, coarse (a few hundred vertices), 12 frames twisting 120 degrees."""
    return twist_bar(frames=12, angle=120.0, cross_divisions=4, length_divisions=11)


@pytest.fixture(scope="session")
def rigid_seq(bar):
    """Frame 0 of the bar moved by a different rigid motion in every frame (seeded)."""
    rng = np.random.default_rng(7)
    V0 = bar.vertices[0]
    T = 9
    q = rng.normal(size=(T, 4))
    R = quat_wxyz_to_matrix(q)
    R[0] = np.eye(3)
    t = rng.normal(scale=2.0, size=(T, 3))
    t[0] = 0
    Vs = np.einsum("tij,nj->tni", R, V0) + t[:, None, :]
    return MeshSequence(Vs, bar.faces, groups=bar.groups), R, t
