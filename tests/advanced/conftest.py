"""Fixtures of tests/advanced: the synthetic biped (built by :mod:`bipedhelpers`)."""

from __future__ import annotations

import pytest

from bipedhelpers import make_biped


@pytest.fixture(scope="session")
def biped():
    return make_biped()
