"""A gizmo drag: cheap warm-started poses within a time budget, then a release that is exactly the
keyframe solve the propagation (and `meshseq edit`) uses."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.pipeline import edit
from meshseq.spacetime import Editor, HandleTarget
from meshseq.studio.session import EditSession

REPLAY_ATOL = 1e-9


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=8, cross_divisions=6, length_divisions=16)


def session(bar, **kw):
    s = EditSession(bar, **kw)
    y = bar.vertices[0, :, 1]
    s.create_handle(int(np.argmin(y)), mode="rings", rings=1, name="base")
    s.create_handle(int(np.argmax(y)), mode="rings", rings=1, name="tip")
    return s


def fresh_keyframe(s, bar, frame, translate, **options):
    """The keyframe as a new Editor solves it from the spec's method (independent of the session)."""
    ed = Editor(bar, {n: h.ids for n, h in s.state.handles.items()}, **options)
    ed.set_keyframe(frame, {"tip": HandleTarget(translate=translate), "base": HandleTarget(translate=[0, 0, 0])})
    return ed.solve_keyframe(frame, init="method")


def test_the_release_is_the_converged_keyframe_solve_and_propagate_keeps_it(bar):
    s = session(bar)
    poses = [s.drag("tip", 3, [0.1 * i, 0.0, 0.05 * i]).copy() for i in range(1, 6)]
    want = fresh_keyframe(s, bar, 3, [0.5, 0.0, 0.25])
    assert not np.array_equal(poses[-1], want)  # the poses are warm, unconverged previews
    assert np.abs(poses[-1] - want).max() > 1e-6
    V = s.drag("tip", 3, [0.5, 0.0, 0.25], final=True)
    assert np.array_equal(V, want)  # the release: bit for bit what a fresh editor computes
    assert np.array_equal(s.display_vertices(3), want)
    out = s.propagate().vertices
    assert np.array_equal(out[3], want)  # one keyframe: the propagation's batch of one is that solve
    assert np.abs(edit(bar, s.to_spec()).vertices - out).max() <= REPLAY_ATOL


def test_the_release_with_another_solver_option_matches_that_option(bar):
    s = session(bar, options={"iterations": 4, "weights": "cotan"})
    for i in range(1, 4):
        s.drag("tip", 5, [0.0, 0.0, 0.1 * i])
    V = s.drag("tip", 5, [0.0, 0.0, 0.3], final=True)
    assert np.array_equal(V, fresh_keyframe(s, bar, 5, [0.0, 0.0, 0.3], iterations=4, weights="cotan"))


def count_iterations(s):
    """Wrap the session's editor so every ALS iteration a pose runs is counted."""
    ed = s.editor()
    calls = []
    orig = ed.solve_keyframe

    def spy(frame, iterations=None, init="warm", repair=True, keep=True):
        calls.append(iterations)
        return orig(frame, iterations=iterations, init=init, repair=repair, keep=keep)

    ed.solve_keyframe = spy
    return calls


def test_a_pose_runs_as_many_iterations_as_fit_in_the_budget(bar):
    s = session(bar, drag_budget=0.0, drag_iterations=3)
    calls = count_iterations(s)
    s.drag("tip", 2, [0.1, 0.0, 0.0])
    assert calls == [1]  # no budget: one warm iteration per pose
    s.drag_budget = 60.0
    calls.clear()
    s.drag("tip", 2, [0.2, 0.0, 0.0])
    assert calls == [1, 1, 1]  # a generous budget: drag_iterations
    calls.clear()
    s.drag("tip", 2, [0.2, 0.0, 0.0], final=True)
    assert calls == [None]  # the release: the editor's full iterations


def test_poses_converge_towards_the_release_over_a_held_drag(bar):
    s = session(bar, drag_budget=0.0)
    want = fresh_keyframe(s, bar, 4, [0.3, 0.0, 0.0])
    err = []
    for _ in range(8):  # the mouse held still: every pose warm-starts from the last
        err.append(np.abs(s.drag("tip", 4, [0.3, 0.0, 0.0]) - want).max())
    assert err[-1] < 0.5 * err[0]
