"""Shared fixtures: the real-data folder, seeded generators, small meshes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("MESHSEQ_DATA", ROOT.parent / "shared" / "data"))


def data_path(*parts: str) -> Path:
    """Path below ``../shared/data``; skips the test with a message where it is absent."""
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not found at {p} (tests read ../shared/data beside the project)")
    return p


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
