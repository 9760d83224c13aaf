"""Shared fixtures: the real-data folder, seeded generators, small meshes."""

from __future__ import annotations

import numpy as np
import pytest

from shared_data import DATA, ROOT, data_path  # noqa: F401  (re-exported for old imports)


@pytest.fixture
def rng():
    return np.random.default_rng(20070805)


@pytest.fixture
def tetra():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    return V, F


@pytest.fixture
def two_triangles():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    return V, F
