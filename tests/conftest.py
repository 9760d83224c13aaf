"""Shared fixtures (seeded generators, small meshes) and the markers of the slow kinds of test.

``make test-fast`` runs ``-m "not realdata and not browser and not render and not blender and not slow"``.
The markers are applied by :mod:`markerguard` (by file name and fixture), which also fails a test that
reads ``../shared/data``, starts Playwright's driver (Chromium) or Blender's Python without carrying
the matching marker, so the fast loop cannot pick one up by mistake.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

# CI (CI=true) runs the property tests on a fixed sequence of examples, so a submission's run is
# reproducible; local runs keep exploring new examples (and keep failures in .hypothesis/)
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

from shared_data import DATA, ROOT, data_path  # noqa: F401  (re-exported for old imports)

# the markers of the slow kinds of test, applied and checked (hooks found by pytest in this namespace)
from markerguard import (  # noqa: E402,F401
    pytest_collection_modifyitems,
    pytest_ignore_collect,
    pytest_runtest_setup,
    pytest_runtest_teardown,
)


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
