"""Big synthetic sequences made chunk by chunk: subdivision, the streamed walker, ``example --subdivide``."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq
from meshseq import datasets
from meshseq.datasets.streamed import midpoint_subdivision, open_example
from meshseq.errors import UsageError
from meshseq.sequence import boundary_loops, connected_components

pytest.importorskip("zarr")


def _areas(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def test_streamed_walker_is_the_walker_bit_for_bit():
    ref = datasets.load("walker", frames=37, legs=6)
    lazy = open_example("walker", frames=37, legs=6)
    assert np.array_equal(lazy.read(), ref.vertices)
    assert np.array_equal(lazy.read(11, 29), ref.vertices[11:29])  # a range is skinned alone
    assert np.array_equal(lazy.faces, ref.faces) and sorted(lazy.groups) == sorted(ref.groups)


def test_midpoint_subdivision_against_a_loop_over_faces():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    S, F1 = midpoint_subdivision(F, 4, 1)
    U = S @ V
    assert U.shape == (4 + 5, 3) and F1.shape == (8, 3)
    # every new triangle of face f: its corners are corners or edge midpoints of f, and its area is a quarter
    for f in range(2):
        a, b, c = V[F[f]]
        allowed = [a, b, c, (a + b) / 2, (b + c) / 2, (c + a) / 2]
        for t in F1[f::2]:
            for p in U[t]:
                assert min(np.linalg.norm(p - q) for q in allowed) < 1e-15
    assert np.allclose(_areas(U, F1).reshape(4, 2).T, _areas(V, F)[:, None] / 4)
    # normals keep their orientation
    n0 = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n1 = np.cross(U[F1[:, 1]] - U[F1[:, 0]], U[F1[:, 2]] - U[F1[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n1, np.tile(n0, (4, 1))) > 0)


@pytest.mark.slow
def test_subdivided_walker_keeps_area_topology_and_planted_soles():
    coarse = datasets.load("walker", frames=40)
    fine = open_example("walker", subdivide=2, frames=40)
    assert fine.n_faces == 16 * coarse.n_faces
    assert boundary_loops(fine.faces) == 0 and connected_components(fine.faces, fine.n_vertices)[0] == 1
    Vf = fine.read(0, 40)
    for t in (0, 17, 39):  # midpoint subdivision tiles each triangle exactly: the total area is unchanged
        assert np.isclose(_areas(Vf[t], fine.faces).sum(), _areas(coarse.vertices[t], coarse.faces).sum(), rtol=1e-12)
    stance = datasets.walker_stance(frames=40)
    for foot, runs in stance.items():
        ids = fine.groups[foot]
        assert ids.size > coarse.groups[foot].size
        for a, b in runs:
            assert np.all(Vf[a : b + 1, ids, 1] == 0.0)
            assert np.all(Vf[a : b + 1, ids] == Vf[a, ids])  # bit-for-bit stationary


def test_open_example_refuses_bad_arguments():
    with pytest.raises(UsageError, match="--subdivide"):
        open_example("walker", subdivide=9)
    with pytest.raises(UsageError, match="nosuch"):
        open_example("walker", nosuch=1)
    with pytest.raises(UsageError, match="unknown sequence"):
        open_example("horse")
