"""The studio's view and action table without a browser: the solver options panel, the input's
up axis, and the shared root frames."""

from __future__ import annotations

import numpy as np
import pytest

from types import SimpleNamespace

from meshseq.spec.models import SolverSpec
from meshseq.studio.actions import ACTIONS
from meshseq.studio.app import Studio
from meshseq.spacetime.roots import sequence_root_frames
from meshseq.studio.session import EditSession
from meshseq.studio.view import SPEC_ONLY_OPTIONS


def gizmo_event(phase, p):
    """A gizmo event of one browser tab: ``phase`` start / update / end at position ``p``, no rotation."""
    return SimpleNamespace(client=object(), client_id=1, phase=phase,
                           target=SimpleNamespace(position=np.asarray(p, float), wxyz=np.array([1.0, 0, 0, 0])))


def test_the_panel_has_every_solver_option_and_sets_it(studio):
    v, s = studio.view, studio.session
    assert set(v.g_options) == set(SolverSpec.model_fields) - set(SPEC_ONLY_OPTIONS)
    assert v.g_options["weights"].options == ("uniform", "cotan")
    assert v.g_options["keyframe_init"].options == ("(default)", "subspace", "linear")
    studio.post("option", option="weights", value="cotan")
    studio.post("option", option="iterations", value="4")  # typed: a number
    studio.post("option", option="refine_target", value="2.5e-1")
    assert studio.wait_idle(60) and not studio.errors, studio.errors
    assert s.to_spec()["solver"] == {"weights": "cotan", "iterations": 4, "refine_target": 0.25}
    studio.post("option", option="iterations", value="2.5")  # refused on the status line, nothing changes
    assert studio.wait_idle(60)
    assert studio.errors == ["error: iterations: expected a whole number, got '2.5'"]
    assert s.options["iterations"] == 4
    studio.post("undo")  # one undo step per option
    assert studio.wait_idle(60) and s.to_spec()["solver"] == {"weights": "cotan", "iterations": 4}
    assert v.g_options["refine_target"].value == "1.2"  # the widget mirrors the session


def test_every_posted_action_is_in_the_table(studio):
    import inspect

    from meshseq.studio import view

    src = inspect.getsource(view)
    import re

    posted = set(re.findall(r'post\("([a-z_]+)"', src)) | set(re.findall(r'self\.post\("([a-z_]+)"', src))
    assert posted and posted <= set(ACTIONS), posted - set(ACTIONS)
    studio.post("no_such_action")
    assert studio.wait_idle(30)
    assert studio.errors == ["error: studio: unknown action 'no_such_action'"]


def test_the_up_axis_of_the_input_is_used(bar):
    # the bar stands along +Y; declared +Z-up (a file saying so), the ground is the lowest z
    seq = bar.replace(up="+Z")
    s = EditSession(seq)
    assert s.up == "+Z" and np.array_equal(s.up_vector, [0, 0, 1])
    assert s.ground_height() == pytest.approx(seq.vertices[..., 2].min())
    assert EditSession(bar).up == "+Y"
    with Studio(seq, port=0) as st:
        c0, up = st.ground
        assert np.array_equal(up, [0, 0, 1]) and c0[2] == pytest.approx(seq.vertices[..., 2].min())
        assert st.server.initial_camera.up[2] == pytest.approx(1.0)
        st.session.detect_footprints([st.session.create_handle(0).name])
        assert st.session.to_spec()["footprints"]["up"] == "+Z"


def test_every_editor_of_a_session_gets_the_librarys_root_frames(bar):
    s = EditSession(bar)
    s.create_handle(0, mode="rings", rings=1)
    ed = s.editor()
    A, b = sequence_root_frames(bar.vertices)
    A0, b0 = ed._root_frames()
    assert np.array_equal(A, A0) and np.array_equal(b, b0)
    s.create_handle(bar.n_vertices - 1, mode="rings", rings=1)
    assert s.editor() is not ed and s.editor()._root_frames()[0] is A0  # one fit for the session


def test_a_gizmo_pose_redraws_the_edited_mesh_and_markers(studio, bar):
    s, v = studio.session, studio.view
    y = bar.vertices[0, :, 1]
    studio.post("create_handle", vertex=int(np.argmin(y)), name="base")
    studio.post("create_handle", vertex=int(np.argmax(y)), name="tip")
    studio.post("frame", key="frame", frame=2)
    assert studio.wait_idle(60) and v.gizmo_for == ("tip", 2)
    c = s.original_centroid("tip", 2)

    v.on_gizmo(gizmo_event("start", c))
    v.on_gizmo(gizmo_event("update", c + [0.3, 0, 0]))
    assert studio.wait_idle(60) and 2 in s.previews and v.drag is not None
    V = s.previews[2]
    assert np.allclose(V[s.state.handles["tip"].ids].mean(0), c + [0.3, 0, 0], atol=0.05)
    assert np.allclose(v.m_edited.vertices, V, atol=1e-6)  # float32 on the wire
    ids = np.concatenate([h.ids for h in s.state.handles.values()])
    assert np.allclose(v.h_points.points, V[ids], atol=1e-6)
    v.on_gizmo(gizmo_event("end", c + [0.3, 0, 0]))
    assert studio.wait_idle(60) and v.drag is None


def test_a_whole_gizmo_drag_is_one_undo_step_and_a_failed_action_leaves_none(studio, bar):
    s, v = studio.session, studio.view
    y = bar.vertices[0, :, 1]
    studio.post("create_handle", vertex=int(np.argmin(y)), name="base")
    studio.post("create_handle", vertex=int(np.argmax(y)), name="tip")
    studio.post("frame", key="frame", frame=3)
    assert studio.wait_idle(60)
    spec_before = s.to_spec()
    c = s.original_centroid("tip", 3)

    v.on_gizmo(gizmo_event("start", c))
    for k in range(1, 6):
        v.on_gizmo(gizmo_event("update", c + [0.05 * k, 0, 0]))
        assert studio.wait_idle(60)  # each pose runs: five drag jobs
    v.on_gizmo(gizmo_event("end", c + [0.25, 0, 0]))
    assert studio.wait_idle(60) and s.state.keyframe_frames() == [3]
    spec_dragged = s.to_spec()
    studio.post("drag", name="tip", frame=None, translate="1308x", rotation="0 0 0", final=True)  # refused
    assert studio.wait_idle(60) and studio.errors and s.to_spec() == spec_dragged
    studio.post("undo")  # the whole drag, not one pose of it, nor the refused offset
    assert studio.wait_idle(60) and s.to_spec() == spec_before
    studio.post("redo")
    assert studio.wait_idle(60) and s.to_spec() == spec_dragged
