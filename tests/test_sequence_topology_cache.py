"""MeshSequence's topology facts follow assignments of ``faces`` / ``vertices`` (issue #10: they were
``cached_property`` values on a mutable dataclass, stale after ``seq.faces = ...``)."""

import numpy as np

from meshseq.core.sequence import MeshSequence


def _two_triangles(apart: bool):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 0], [6, 5, 0]])
    F = np.array([[0, 1, 2], [3, 4, 5]]) if apart else np.array([[0, 1, 2], [1, 3, 2]])
    return V, F


def test_faces_assignment_updates_components_and_loops():
    V, F_joined = _two_triangles(apart=False)
    _, F_apart = _two_triangles(apart=True)
    seq = MeshSequence(V, F_joined)
    # independent counts: a quad of two triangles = 1 component, 1 boundary loop (vertices 4, 5 are unused)
    assert (seq.n_components, seq.n_boundary_loops) == (1, 1)
    assert seq.summary()["components"] == 1
    seq.faces = F_apart  # two separate triangles
    assert (seq.n_components, seq.n_boundary_loops) == (2, 2)
    assert seq.summary()["components"] == 2 and seq.summary()["boundary_loops"] == 2


def test_vertices_assignment_drops_the_facts_too():
    V, F = _two_triangles(apart=True)
    seq = MeshSequence(V, F)
    assert seq.n_components == 2
    seq.vertices = np.concatenate([seq.vertices, seq.vertices + 1.0])  # more frames, same vertex count
    assert "_topology" not in seq.__dict__
    assert seq.n_components == 2


def test_replace_and_copy_start_fresh():
    V, F_joined = _two_triangles(apart=False)
    _, F_apart = _two_triangles(apart=True)
    seq = MeshSequence(V, F_joined)
    assert seq.n_components == 1
    assert seq.replace(faces=F_apart).n_components == 2
    assert seq.copy().n_components == 1
