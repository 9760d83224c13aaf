"""Studio state logic, region growing and coalescing, without a browser."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from meshseq.errors import UsageError
from meshseq.studio.regions import (
    grow_region,
    pick_vertex,
    ray_plane,
    ring_region,
    sphere_region,
    vertex_graph,
)
from meshseq.studio.state import StudioState
from meshseq.studio.throttle import LatestOnly


def grid(nx=6, ny=6):
    """A flat (nx, ny) vertex grid in the z=0 plane, spacing 1, row-major ids."""
    xs, ys = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
    V = np.c_[xs.ravel(), ys.ravel(), np.zeros(nx * ny)]
    F = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            F += [[a, a + 1, a + nx + 1], [a, a + nx + 1, a + nx]]
    return V, np.array(F, np.int64)


# -- regions ---------------------------------------------------------------

def test_ring_region_tetra_and_grid(tetra):
    V, F = tetra
    A = vertex_graph(F, 4)
    assert ring_region(A, 0, 0).tolist() == [0]
    assert ring_region(A, 0, 1).tolist() == [0, 1, 2, 3]
    V, F = grid()
    A = vertex_graph(F, len(V))
    one = ring_region(A, 14, 1)  # interior vertex of the 6x6 grid: valence 6
    assert one.size == 7 and 14 in one
    two = ring_region(A, 14, 2)
    assert set(one) < set(two)
    assert ring_region(A, 14, 100).size == len(V)


def test_sphere_region_radius_and_connectivity():
    V, F = grid()
    A = vertex_graph(F, len(V))
    ids = sphere_region(V, A, 14, 1.0)
    assert sorted(ids.tolist()) == [8, 13, 14, 15, 20]
    assert sphere_region(V, A, 14, 0.0).tolist() == [14]
    # a second sheet close by (z = 0.5) is inside the ball but not connected: left out
    V2 = np.vstack([V, V + [0, 0, 0.5]])
    F2 = np.vstack([F, F + len(V)])
    A2 = vertex_graph(F2, len(V2))
    ids2 = sphere_region(V2, A2, 14, 1.0)
    assert ids2.max() < len(V)
    assert np.array_equal(grow_region(V, A, 14, "sphere", radius=1.0), ids)
    assert np.array_equal(grow_region(V, A, 14, "rings", rings=1), ring_region(A, 14, 1))


@pytest.mark.parametrize("bad", [-1, 36, 2.5, "3", True])
def test_region_rejects_bad_seed(bad):
    V, F = grid()
    A = vertex_graph(F, len(V))
    with pytest.raises(UsageError, match="vertex id"):
        ring_region(A, bad, 1)


def test_region_rejects_bad_args():
    V, F = grid()
    A = vertex_graph(F, len(V))
    with pytest.raises(UsageError, match="radius"):
        sphere_region(V, A, 0, -1)
    with pytest.raises(UsageError, match="rings"):
        ring_region(A, 0, -2)
    with pytest.raises(UsageError, match="region mode"):
        grow_region(V, A, 0, "cube")


def test_pick_vertex_ray():
    V, F = grid()
    # straight down onto (2.1, 3.2): nearest corner of the hit triangle is vertex (2, 3) = 20
    assert pick_vertex(V, F, (2.1, 3.2, 5.0), (0, 0, -1)) == 20
    assert pick_vertex(V, F, (2.1, 3.2, 5.0), (0, 0, 1)) is None  # pointing away
    assert pick_vertex(V, F, (20, 20, 5.0), (0, 0, -1)) is None  # outside
    # two sheets: the first hit wins
    V2 = np.vstack([V, V + [0, 0, 1.0]])
    F2 = np.vstack([F, F + len(V)])
    assert pick_vertex(V2, F2, (2.1, 3.2, 5.0), (0, 0, -2)) == 20 + len(V)
    p = ray_plane((0, 5, 0), (1, -1, 0), (0, 0, 0), (0, 1, 0))
    assert np.allclose(p, [5, 0, 0])
    assert ray_plane((0, 5, 0), (1, 0, 0), (0, 0, 0), (0, 1, 0)) is None


# -- state -----------------------------------------------------------------

def test_handles_add_remove_rename_select():
    s = StudioState(n_frames=10, n_vertices=36, fps=24)
    h1 = s.add_handle([3, 1, 2, 2])
    assert h1.name == "handle_1" and h1.ids.tolist() == [1, 2, 3] and s.selected == "handle_1"
    h2 = s.add_handle([10, 11], name="foot")
    assert h2.color != h1.color and s.selected == "foot"
    with pytest.raises(UsageError, match="already used"):
        s.add_handle([20], name="foot")
    with pytest.raises(UsageError, match="overlaps handle 'foot'"):
        s.add_handle([11, 12])
    with pytest.raises(UsageError, match="0..35"):
        s.add_handle([36])
    with pytest.raises(UsageError, match="at least one vertex"):
        s.add_handle([])
    s.set_color("foot", (1, 2, 3))
    assert s.handles["foot"].color == (1, 2, 3)
    with pytest.raises(UsageError, match="colour"):
        s.set_color("foot", (1, 2, 300))
    s.rename_handle("foot", "left_foot")
    assert list(s.handles) == ["handle_1", "left_foot"] and s.selected == "left_foot"
    s.remove_handle("left_foot")
    assert s.selected == "handle_1"
    with pytest.raises(UsageError, match="no handle named 'nope'"):
        s.remove_handle("nope")
    assert s.next_name() == "handle_2"


def test_keyframes_pin_others_and_remove():
    s = StudioState(n_frames=10, n_vertices=36)
    s.add_handle([0, 1], name="a")
    s.add_handle([5, 6], name="b")
    v0 = s.version
    edits = s.set_target(4, "a", [0.1, 0, 0])
    assert set(edits) == {"a", "b"} and edits["b"].is_identity()
    assert np.allclose(edits["a"].translate, [0.1, 0, 0]) and edits["a"].rotation is None
    s.set_target(4, "a", [0.2, 0, 0])  # re-drag at the same keyframe replaces the target
    assert np.allclose(s.edit_at(4, "a").translate, [0.2, 0, 0])
    s.set_target(7, "b", [0, 0.3, 0], rotation=np.eye(3))
    assert s.keyframe_frames() == [4, 7]
    assert s.version > v0
    md = s.timeline_markdown()
    assert "[4]" in md and "[7]" in md
    s.remove_keyframe(4)
    assert s.keyframe_frames() == [7]
    with pytest.raises(UsageError, match="not a keyframe"):
        s.remove_keyframe(4)
    with pytest.raises(UsageError, match="rotation"):
        s.set_target(7, "a", [0, 0, 0], rotation=np.diag([1.0, 1, -1]))
    with pytest.raises(UsageError, match="translate"):
        s.set_target(7, "a", [0, 0])
    with pytest.raises(UsageError, match="keyframe"):
        s.set_target(10, "a", [0, 0, 0])
    # removing a handle drops its edits, and keyframes left empty
    s.remove_handle("b")
    assert s.keyframe_frames() == [7] and set(s.keyframes[7]) == {"a"}
    s.remove_handle("a")
    assert s.keyframe_frames() == []


def test_no_pinning_when_off():
    s = StudioState(n_frames=3, n_vertices=10)
    s.pin_others = False
    s.add_handle([0], name="a")
    s.add_handle([1], name="b")
    assert set(s.set_target(1, "a", [1, 0, 0])) == {"a"}


def test_playback_and_frames():
    s = StudioState(n_frames=5, n_vertices=3, fps=10)
    assert not s.tick(1.0)  # paused
    s.play()
    assert not s.tick(0.05)
    assert s.tick(0.06) and s.frame == 1
    assert s.tick(0.35) and s.frame == 4
    assert s.tick(0.1) and s.frame == 0  # loops
    s.set_frame(3)
    with pytest.raises(UsageError, match="0..4"):
        s.set_frame(5)
    with pytest.raises(UsageError, match="fps"):
        s.set_fps(0)
    with pytest.raises(UsageError, match="view"):
        s.set_view("xray")
    s.set_view("overlay")
    s.set_region(mode="rings", rings=3)
    assert s.region_mode == "rings" and s.rings == 3
    with pytest.raises(UsageError, match="radius"):
        s.set_region(radius=0)


def test_result_staleness():
    s = StudioState(n_frames=3, n_vertices=4)
    assert s.result_stale
    s.add_handle([0])
    s.mark_propagated()
    assert not s.result_stale
    s.set_target(1, "handle_1", [0, 1, 0])
    assert s.result_stale


# -- coalescing ------------------------------------------------------------

def _held_worker(first, key=None):
    """A LatestOnly whose worker holds job ``first`` until ``gate`` is set; returns (worker, gate, seen).

    Waits until the worker has really taken ``first`` (no sleep-and-hope), so later submits queue.
    """
    seen = []
    gate = threading.Event()

    def job(x):
        gate.wait(5)
        seen.append(x)

    w = LatestOnly(job)
    w.submit(first, key=key)
    deadline = time.monotonic() + 5
    while w.pending() and time.monotonic() < deadline:
        time.sleep(0.001)
    assert not w.pending(), "the worker did not take the first job"
    return w, gate, seen


def test_latest_only_coalesces_a_burst():
    w, gate, seen = _held_worker(0, key="drag")
    try:
        for i in range(1, 101):
            w.submit(i, key="drag")
        assert w.pending() == 1
        gate.set()
        assert w.wait_idle(5)
        assert seen == [0, 100]
        assert w.submitted == 101 and w.run == 2 and w.dropped == 99
    finally:
        w.close()


def test_latest_only_barriers_keep_order_and_keys_do_not_mix():
    w, gate, seen = _held_worker("first", key="drag")
    try:
        w.submit("d1", key="drag")
        w.submit("s1", key="scrub")
        w.submit("d2", key="drag")  # replaces d1, not s1
        w.submit("release")  # barrier
        w.submit("d3", key="drag")  # after the barrier: cannot replace d2
        w.submit("d4", key="drag")  # replaces d3
        gate.set()
        assert w.wait_idle(5)
        assert seen == ["first", "s1", "d2", "release", "d4"]
    finally:
        w.close()


def test_latest_only_survives_errors():
    errors = []
    out = []

    def job(x):
        if x == "bad":
            raise UsageError("boom")
        out.append(x)

    w = LatestOnly(job, on_error=errors.append)
    try:
        w.submit("bad")
        w.submit("good")
        assert w.wait_idle(5)
        assert out == ["good"] and isinstance(errors[0], UsageError)
    finally:
        w.close()
    w.submit("after close")  # ignored
    assert w.pending() == 0


def _reference_coalesce(jobs):
    """What LatestOnly must run for ``jobs`` [(payload, key)] submitted while the worker is busy."""
    queue = []
    for payload, key in jobs:
        if key is not None:
            for i in range(len(queue) - 1, -1, -1):
                if queue[i][1] is None:
                    break
                if queue[i][1] == key:
                    del queue[i]
                    break
        queue.append((payload, key))
    return [p for p, _ in queue]


@settings(max_examples=40, deadline=None)
@given(hst.lists(hst.sampled_from([None, "drag", "frame", "show"]), max_size=30))
def test_latest_only_matches_its_model(keys):
    jobs = list(enumerate(keys))
    w, gate, seen = _held_worker("busy")
    try:
        for payload, key in jobs:
            w.submit(payload, key=key)
        gate.set()
        assert w.wait_idle(5)
    finally:
        w.close()
    expected = _reference_coalesce(jobs)
    assert seen == ["busy"] + expected
    # every barrier runs, in order; each key's last job before a barrier survives
    assert [p for p, k in jobs if k is None] == [p for p in expected if keys[p] is None]
    assert w.dropped == len(jobs) - len(expected)


@settings(max_examples=25, deadline=None)
@given(hst.integers(0, 35), hst.integers(0, 4), hst.floats(0, 4))
def test_regions_grow_monotonically(seed, k, r):
    V, F = grid()
    A = vertex_graph(F, len(V))
    a, b = ring_region(A, seed, k), ring_region(A, seed, k + 1)
    assert seed in a and set(a) <= set(b)
    s1, s2 = sphere_region(V, A, seed, r), sphere_region(V, A, seed, r + 0.5)
    assert seed in s1 and set(s1) <= set(s2)
    assert np.all(np.linalg.norm(V[s1] - V[seed], axis=1) <= r)
