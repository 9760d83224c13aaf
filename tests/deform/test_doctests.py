"""The docstring examples of the geometry / rotations / linalg / deform modules run."""

import doctest
import importlib

import pytest

MODULES = [
    "meshseq.geometry.adjacency",
    "meshseq.geometry.laplacian",
    "meshseq.geometry.mvc",
    "meshseq.rotations.fit",
    "meshseq.linalg.cholesky",
    "meshseq.deform.deformer",
    "meshseq.deform.handles",
]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    res = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert res.attempted > 0, f"{name} has no docstring examples"
    assert res.failed == 0
