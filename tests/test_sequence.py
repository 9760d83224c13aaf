"""meshseq.sequence: the degenerate-face test and the summary ``meshseq info`` prints."""

from __future__ import annotations

import doctest
import warnings

import numpy as np
import pytest

import meshseq.sequence
from meshseq import MeshSequence, MeshWarning
from meshseq.sequence import degenerate_faces, isolated_vertices, validate_mesh
from meshseq.tolerances import DEGENERATE_AREA_RTOL


def _defects():
    """Two triangles (one boundary loop), a separate flat triangle, an isolated vertex."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [7, 0, 0], [9, 9, 9]])
    F = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]], np.int64)
    return V, F


def test_doctests():
    res = doctest.testmod(meshseq.sequence)
    assert res.attempted >= 3 and res.failed == 0


def test_streaming_doctests():
    import meshseq.streaming

    res = doctest.testmod(meshseq.streaming)  # its module example had a wrong vertex count nobody ran
    assert res.attempted >= 3 and res.failed == 0


def test_degenerate_faces_tiny_cases():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 0, 2], [2, 1, 0]], np.int64)
    np.testing.assert_array_equal(degenerate_faces(V, F), [False, True, True, False])
    # a frame axis gives one row per frame; frame 1 flattens the first face
    flat = V.copy()
    flat[2] = [0.5, 0, 0]
    D = degenerate_faces(np.stack([V, flat, V]), F)
    assert D.shape == (3, 4)
    np.testing.assert_array_equal(D[:, 0], [False, True, False])
    np.testing.assert_array_equal(D[:, 2], [True, True, True])     # a repeated corner in every frame


def test_degenerate_faces_relative_to_the_mesh_size():
    # a sliver of height h in a unit-sized mesh: degenerate exactly when (2 * area)^2 <= rtol * diag^4
    h0 = np.sqrt(DEGENERATE_AREA_RTOL)           # |e1 x e2| = h for a unit base, diag ~ 1
    for scale in (1e-6, 1.0, 1e6):               # the test does not depend on units
        for h, expect in ((0.5 * h0, True), (4 * h0, False)):
            V = scale * np.array([[0.0, 0, 0], [1, 0, 0], [0.5, h, 0]])
            assert bool(degenerate_faces(V, np.array([[0, 1, 2]]))[0]) is expect, (scale, h)


def test_degenerate_faces_chunks_give_the_same_answer(monkeypatch, rng):
    Vs = rng.standard_normal((7, 30, 3))
    Vs[3, 5] = Vs[3, 6]                          # a collapsed edge in frame 3
    F = rng.integers(0, 30, (40, 3))
    whole = degenerate_faces(Vs, F)
    monkeypatch.setattr(meshseq.sequence, "_DEGENERATE_CHUNK", 2 * F.shape[0])   # two frames per chunk
    np.testing.assert_array_equal(degenerate_faces(Vs, F), whole)
    for t in range(7):
        np.testing.assert_array_equal(degenerate_faces(Vs[t], F), whole[t])
    hit = (F == 5).any(axis=1) & (F == 6).any(axis=1)   # faces with the collapsed edge
    assert hit.any() and np.all(whole[3][hit])


def test_validator_warning_counts_what_degenerate_faces_finds():
    V, F = _defects()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        validate_mesh(V, F, source="d.obj", warn=True)
    messages = [str(w.message) for w in caught]
    assert "d.obj: 1 degenerate face(s) (zero area)" in messages
    assert "d.obj: 1 isolated vertex/vertices (in no face)" in messages
    np.testing.assert_array_equal(isolated_vertices(F, 8), [False] * 7 + [True])


def test_summary_of_defects():
    V, F = _defects()
    s = MeshSequence(V, F, fps=10, name="d", groups={"b": [1, 2], "a": [0]}).summary()
    assert (s["frames"], s["vertices"], s["faces"], s["fps"], s["duration_s"]) == (1, 8, 3, 10.0, 0.1)
    assert (s["components"], s["boundary_loops"], s["closed"]) == (2, 2, False)
    assert (s["degenerate_faces"], s["degenerate_faces_any_frame"], s["isolated_vertices"]) == (1, 1, 1)
    assert s["bbox"] == {"min": [0.0, 0.0, 0.0], "max": [9.0, 9.0, 9.0], "diagonal": pytest.approx(9 * np.sqrt(3))}
    assert list(s["groups"].items()) == [("a", 1), ("b", 2)] and s["name"] == "d"
    assert s["connectivity"] == "constant"


def test_summary_of_a_closed_moving_mesh(tetra):
    V, F = tetra
    Vs = np.stack([V, 2 * V + 1, V * [1, 1, 0]])   # the last frame flattens it: vertex 3 onto vertex 0
    s = MeshSequence(Vs, F, fps=24).summary()
    assert s["closed"] is True and s["boundary_loops"] == 0 and s["components"] == 1
    assert s["degenerate_faces"] == 0 and s["degenerate_faces_any_frame"] == 2
    assert s["bbox"]["min"] == [0.0, 0.0, 0.0] and s["bbox"]["max"] == [3.0, 3.0, 3.0]
    assert s["name"] is None and s["groups"] == {} and s["duration_s"] == pytest.approx(3 / 24)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.integers(0, 7), st.integers(0, 7), st.integers(0, 7)), min_size=1, max_size=30))
def test_mesh_checks_match_a_brute_force_count(faces):
    """Duplicates, edge use and boundary edges against dict/set counting of the same faces."""
    from meshseq.sequence import duplicate_faces, edge_face_counts, non_manifold_edges

    F = np.array(faces, dtype=np.int64)
    seen, dup = set(), []
    for f in faces:
        key = frozenset(f) if len(set(f)) == 3 else tuple(sorted(f))
        dup.append(key in seen)
        seen.add(key)
    assert duplicate_faces(F).tolist() == dup
    use: dict = {}
    for f, d in zip(faces, dup):
        if d:
            continue
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a != b:
                use[(min(a, b), max(a, b))] = use.get((min(a, b), max(a, b)), 0) + 1
    E, counts = edge_face_counts(F)
    assert dict(zip(map(tuple, E.tolist()), counts.tolist())) == use
    assert non_manifold_edges(F) == sum(c > 2 for c in use.values())


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_bbox_is_the_smallest_and_largest_of_each_coordinate(dtype):
    """MeshSequence.bbox and LazySequence.bbox against a loop over every point, NaN and float32 included."""
    from meshseq.core.lazy import ArrayFrames, LazySequence
    from meshseq.core.sequence import coordinate_bounds

    rng = np.random.default_rng(3)
    V = (rng.normal(size=(5, 7, 3)) * [1, 10, 100]).astype(dtype)
    F = np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]])
    pts = V.reshape(-1, 3).tolist()
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    got = coordinate_bounds(V)
    assert [g.dtype for g in got] == [np.dtype(dtype)] * 2
    assert got[0].tolist() == lo and got[1].tolist() == hi
    seq = MeshSequence(V, F)
    assert seq.bbox[0].tolist() == lo and seq.bbox[1].tolist() == hi
    lazy = LazySequence(ArrayFrames(V), F)
    assert [x.tolist() for x in lazy.bbox] == [lo, hi]
    assert lazy.summary()["bbox"]["min"] == lo and lazy.summary()["bbox"]["max"] == hi
    W = V.copy()
    W[2, 3, 1] = np.nan
    assert np.isnan(coordinate_bounds(W)[0][1]) and np.isnan(coordinate_bounds(W)[1][1])
    assert coordinate_bounds(W)[0][0] == lo[0]
