"""Per-tab view state without a browser: two (or more) tabs of one studio, each a fake client (a real
viser client handle nobody reads, ``tabhelpers``).  Each tab has its own frame, selection, view mode
and panel texts; the edit (handles, keyframes, result, undo) is shared and every tab shows it at its
own frame; a job acts on the frame and selection of the tab that posted it; one drag owns the gizmo;
a late tab starts fresh; closed tabs leave nothing behind."""

from __future__ import annotations

import gc
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from tabhelpers import fake_client, fake_tab

from meshseq.studio.state import StudioState, Tabs, TabState
from meshseq.studio.view import StudioView


# -- the state model -----------------------------------------------------------------
def test_tabs_first_takes_the_scripts_view_later_ones_start_fresh_and_close_frees():
    tabs = Tabs(n_frames=10, fps=24)
    assert tabs.default is tabs.script and len(tabs) == 0
    tabs.script.frame, tabs.script.selected, tabs.script.radius = 4, "tip", 0.5
    a = tabs.open(1)
    assert (a.frame, a.selected, a.radius) == (4, "tip", 0.5) and a is not tabs.script
    b = tabs.open(2)
    assert (b.frame, b.selected, b.view, b.playing) == (0, None, "edited", False) and b.radius == 0.5
    assert tabs.default is a  # the oldest open tab
    assert tabs.open(2) is b  # opening twice is one tab
    assert tabs.close(1) is a and tabs.default is b and tabs.get(1) is None
    assert tabs.close(1) is None
    tabs.close(2)
    assert len(tabs) == 0 and tabs.default is tabs.script


def test_state_reads_the_tab_bound_on_its_thread():
    st = StudioState(n_frames=10, n_vertices=20)
    a, b = st.tabs.open(1), st.tabs.open(2)
    with st.tabs.bind(b):
        st.set_frame(7)
        st.status = "b's"
        seen = {}
        t = threading.Thread(target=lambda: seen.setdefault("frame", st.frame))  # another thread: the default
        t.start()
        t.join()
    assert (a.frame, b.frame, seen["frame"], st.frame) == (0, 7, 0, 0)
    assert (a.status, b.status) == ("ready", "b's")
    with st.tabs.bind(a):
        st.play(True)
    assert a.playing and not b.playing
    assert a.tick(1 / a.fps) and a.frame == 1 and b.frame == 7  # each tab plays on its own


def test_selections_follow_renames_and_deletes_in_every_tab():
    st = StudioState(n_frames=5, n_vertices=30)
    a, b = st.tabs.open(1), st.tabs.open(2)
    with st.tabs.bind(a):
        st.add_handle([1, 2], name="foot")
        st.add_handle([5, 6], name="head")
    assert a.selected == "head" and b.selected is None  # a new handle is selected where it was made
    with st.tabs.bind(b):
        st.select("foot")
    st.rename_handle("foot", "left_foot")
    assert b.selected == "left_foot" and a.selected == "head"
    st.remove_handle("head")
    assert a.selected == "left_foot" and b.selected == "left_foot"
    before = {n: h.ids.copy() for n, h in st.handles.items()}
    st.rename_handle("left_foot", "lf")  # as undo does it: the handles replaced wholesale
    b.selected = "left_foot"
    st.fix_selections(before)
    assert b.selected == "lf"  # found by its vertices


# -- the studio with fake tabs -------------------------------------------------------
def ends(bar):
    y = bar.vertices[0, :, 1]
    return int(np.argmin(y)), int(np.argmax(y))


@pytest.fixture
def two(studio, bar):
    """The studio with tab A (the fixture's) and tab B; handles base and tip; A at frame 2 on the tip,
    B at frame 4 on the base."""
    a = studio.view
    b = fake_tab(studio)
    base, tip = ends(bar)
    a.post("region", mode="rings", rings="1")
    a.post("create_handle", vertex=str(base), name="base")
    a.post("create_handle", vertex=str(tip), name="tip")
    a.post("frame", key="frame", frame=2)
    b.post("select", name="base")
    b.post("frame", key="frame", frame=4)
    assert studio.wait_idle(120) and not studio.errors, studio.errors
    return studio, a, b


def test_frame_selection_view_and_texts_are_per_tab(two, bar):
    studio, a, b = two
    assert (a.tab.frame, a.tab.selected, b.tab.frame, b.tab.selected) == (2, "tip", 4, "base")
    # each tab's widgets and scene show its own frame and selection
    assert a.g_frame.value == 2 and b.g_frame.value == 4
    assert a.g_handle.value == "tip" and b.g_handle.value == "base"
    assert np.allclose(a.m_edited.vertices, bar.vertices[2], atol=1e-6)
    assert np.allclose(b.m_edited.vertices, bar.vertices[4], atol=1e-6)
    assert a.gizmo_for == ("tip", 2) and b.gizmo_for == ("base", 4)
    # the view mode too
    b.post("view", view="overlay")
    a.post("play", on=True)
    assert studio.wait_idle(60)
    a.post("play", on=False)
    assert studio.wait_idle(60)
    assert a.tab.view == "edited" and b.tab.view == "overlay" and a.g_view.value == "edited"
    assert b.tab.frame == 4 and not b.tab.playing  # A's playback did not move B
    # typed text stays in its tab until applied
    a.g_offset.value = "0.3 0 0"
    a.g_name.value = "typed in A"
    assert b.g_offset.value == "0 0 0" and b.g_name.value == ""
    # and a job acts on the frame and handle of the tab that posted it
    b.g_offset.value = "0 0.1 0"
    b.on_apply_offset(None)
    assert studio.wait_idle(120) and not studio.errors, studio.errors
    s = studio.session
    assert s.state.keyframe_frames() == [4]
    assert np.allclose(s.state.keyframes[4]["base"].translate, [0, 0.1, 0])


def test_an_edit_shows_in_every_tab_at_its_own_frame_and_undo_anywhere_undoes_it(two, bar):
    studio, a, b = two
    s = studio.session
    a.g_offset.value = "0.2 0 0"
    a.on_apply_offset(None)  # A: the tip at frame 2
    assert studio.wait_idle(120) and not studio.errors, studio.errors
    V2 = s.previews[2]
    assert np.allclose(a.m_edited.vertices, V2, atol=1e-5)
    assert np.allclose(b.m_edited.vertices, bar.vertices[4], atol=1e-6)  # B stays at its frame
    assert "keyframe" in b.g_timeline.content and "[2]" in b.g_timeline.content  # ... and sees the keyframe
    assert b.tab.status.startswith("another tab:")
    b.post("frame", key="frame", frame=2)
    assert studio.wait_idle(60)
    assert np.allclose(b.m_edited.vertices, V2, atol=1e-5)  # at A's frame B sees A's edit
    assert a.tab.frame == 2 and b.tab.selected == "base"
    a.post("select", name="base")  # A selects something else after its edit (not an undo step)
    # B undoes A's edit: gone in both, and both are told
    b.post("undo")
    assert studio.wait_idle(60) and not studio.errors, studio.errors
    assert s.state.keyframe_frames() == []
    assert np.allclose(a.m_edited.vertices, bar.vertices[2], atol=1e-6)
    assert np.allclose(b.m_edited.vertices, bar.vertices[2], atol=1e-6)
    assert "undid move handle" in a.g_status.content and "undid move handle" in b.g_status.content
    assert a.tab.selected == "base" and b.tab.selected == "base"  # B's undo leaves A's selection alone
    a.post("redo")
    assert studio.wait_idle(120) and s.state.keyframe_frames() == [2]
    assert "redid move handle" in b.g_status.content


def test_propagated_result_shows_in_each_tab_at_its_frame(two, bar):
    studio, a, b = two
    s = studio.session
    a.g_offset.value = "0.2 0 0"
    a.on_apply_offset(None)
    a.post("propagate")
    assert studio.wait_idle(300) and not studio.errors, studio.errors
    a.post("play", on=False)
    a.post("frame", key="frame", frame=1)
    b.post("frame", key="frame", frame=5)
    assert studio.wait_idle(60)
    assert np.allclose(a.m_edited.vertices, s.edited.vertices[1], atol=1e-5)
    assert np.allclose(b.m_edited.vertices, s.edited.vertices[5], atol=1e-5)
    assert not np.allclose(s.edited.vertices[5], bar.vertices[5], atol=1e-4)  # the edit reaches frame 5
    assert a.g_progress.value == 100.0 and b.g_progress.value == 100.0  # both saw the progress
    assert not b.tab.playing  # the result plays in the tab that propagated


def test_one_drag_owns_the_gizmo_across_tabs(two, bar):
    studio, a, b = two
    s = studio.session
    told = []
    client = SimpleNamespace(add_notification=lambda title, body, **kw: told.append(body))
    b.post("select", name="tip")
    b.post("frame", key="frame", frame=2)
    assert studio.wait_idle(60) and b.gizmo_for == ("tip", 2)
    c = s.original_centroid("tip", 2)

    def ev(view, phase, pos):
        target = SimpleNamespace(position=np.asarray(pos, float), wxyz=np.array([1.0, 0, 0, 0]))
        return SimpleNamespace(client=client, client_id=view.client_id, target=target, phase=phase)

    a.on_gizmo(ev(a, "start", c))
    a.on_gizmo(ev(a, "update", c + [0.1, 0, 0]))
    b.on_gizmo(ev(b, "start", c))  # B grabs its gizmo meanwhile: refused, and told
    assert told and "another tab" in told[0] and studio.owner.view is a
    b.on_gizmo(ev(b, "update", c + [0, 0.5, 0]))
    b.on_gizmo(ev(b, "end", c + [0, 0.5, 0]))
    a.on_gizmo(ev(a, "end", c + [0.1, 0, 0]))
    assert studio.wait_idle(60) and studio.owner.view is None
    assert np.allclose(s.state.keyframes[2]["tip"].translate, [0.1, 0, 0])  # A's drag only
    assert np.allclose(b.gizmo.position, c + [0.1, 0, 0])  # B's gizmo put back where A left it
    # now B may drag
    b.on_gizmo(ev(b, "start", c + [0.1, 0, 0]))
    b.on_gizmo(ev(b, "update", c + [0.1, 0.05, 0]))
    b.on_gizmo(ev(b, "end", c + [0.1, 0.05, 0]))
    assert studio.wait_idle(60)
    assert np.allclose(s.state.keyframes[2]["tip"].translate, [0.1, 0.05, 0])
    # each drag is one undo step
    s.undo()
    assert np.allclose(s.state.keyframes[2]["tip"].translate, [0.1, 0, 0])
    s.undo()
    assert s.state.keyframe_frames() == []


def test_a_drag_pose_is_sent_only_to_tabs_showing_its_frame(two, bar):
    # counted on each client's outgoing buffer: a tab at another frame is sent nothing per pose
    studio, a, b = two
    s = studio.session
    c = s.original_centroid("tip", 2)
    target = SimpleNamespace(position=c, wxyz=np.array([1.0, 0, 0, 0]))

    def ev(phase, pos):
        target.position = np.asarray(pos, float)
        return SimpleNamespace(client=object(), client_id=a.client_id, target=target, phase=phase)

    def queued(view):
        return view.client._websock_connection.get_message_buffer().message_counter

    a.on_gizmo(ev("start", c))
    a.on_gizmo(ev("update", c + [0.05, 0, 0]))
    assert studio.wait_idle(120) and 2 in s.previews
    na, nb = queued(a), queued(b)
    a.on_gizmo(ev("update", c + [0.1, 0, 0]))
    assert studio.wait_idle(60)
    assert queued(a) > na and queued(b) == nb  # B is at frame 4: nothing for it
    b.post("frame", key="frame", frame=2)
    assert studio.wait_idle(60)
    nb = queued(b)
    a.on_gizmo(ev("update", c + [0.15, 0, 0]))
    assert studio.wait_idle(60)
    assert queued(b) > nb and np.allclose(b.m_edited.vertices, s.previews[2], atol=1e-5)  # B at frame 2 follows
    a.on_gizmo(ev("end", c + [0.15, 0, 0]))
    assert studio.wait_idle(120) and not studio.errors, studio.errors


def test_a_tab_closed_mid_drag_releases_the_gizmo_at_its_last_pose(two, bar):
    studio, a, b = two
    s = studio.session
    c = s.original_centroid("base", 4)
    target = SimpleNamespace(position=c, wxyz=np.array([1.0, 0, 0, 0]))
    ev = lambda phase, pos: SimpleNamespace(client=object(), client_id=b.client_id,  # noqa: E731
                                            target=SimpleNamespace(position=np.asarray(pos, float),
                                                                   wxyz=target.wxyz), phase=phase)
    b.on_gizmo(ev("start", c))
    b.on_gizmo(ev("update", c + [0, 0.07, 0]))
    assert studio.owner.view is b
    studio.close_tab(b.client_id)
    assert studio.wait_idle(120) and not studio.errors, studio.errors
    assert studio.owner.view is None and b.client_id not in studio.views
    assert np.allclose(s.state.keyframes[4]["base"].translate, [0, 0.07, 0])
    s.undo()  # one step, closed
    assert s.state.keyframe_frames() == []


def test_a_late_tab_gets_the_edit_and_a_fresh_view(two, bar):
    studio, a, b = two
    s = studio.session
    a.g_offset.value = "0.2 0 0"
    a.on_apply_offset(None)
    assert studio.wait_idle(120)
    late = fake_tab(studio)
    assert (late.tab.frame, late.tab.selected, late.tab.view) == (0, None, "edited")
    assert late.g_handle.options == ("(none)", "base", "tip") and late.g_handle.value == "(none)"
    assert "[2]" in late.g_timeline.content and not late.gizmo.visible
    assert np.allclose(late.m_edited.vertices, s.display_vertices(0), atol=1e-6)
    assert late.h_points is not None and late.h_points.points.shape[0] == sum(h.ids.size for h in s.state.handles.values())
    late.post("frame", key="frame", frame=2)
    assert studio.wait_idle(60)
    assert np.allclose(late.m_edited.vertices, s.previews[2], atol=1e-5)
    assert (a.tab.frame, b.tab.frame) == (2, 4)


def test_many_tabs_opening_and_closing_leave_nothing_behind(studio, bar):
    studio.post("create_handle", vertex=0)
    assert studio.wait_idle(120)
    handlers = {k: len(v) for k, v in studio.server._websock_server._incoming_handlers.items()}

    def cycle(n):
        for _ in range(n):
            v = fake_tab(studio)
            v.post("frame", key="frame", frame=3)
            v.post("select", name=None)
            studio.close_tab(v.client_id)
        assert studio.wait_idle(60)
        gc.collect()

    cycle(3)
    views0 = sum(isinstance(o, StudioView) for o in gc.get_objects())
    tabs0 = sum(isinstance(o, TabState) for o in gc.get_objects())
    cycle(30)
    assert len(studio.tabs) == 1 and list(studio.views) == [studio.view.client_id]
    assert sum(isinstance(o, StudioView) for o in gc.get_objects()) <= views0
    assert sum(isinstance(o, TabState) for o in gc.get_objects()) <= tabs0
    after = {k: len(v) for k, v in studio.server._websock_server._incoming_handlers.items()}
    assert after == handlers  # no server-wide handler per tab
    assert not studio.errors, studio.errors


def test_a_tab_that_leaves_before_its_view_is_made_gets_none(studio):
    c = fake_client(studio)
    gate = threading.Event()
    orig = studio._run_job
    studio._worker._fn = lambda job: (gate.wait(10), orig(job))
    tab = studio.tabs.open(c.client_id)
    studio.post("connect", tab=tab, client=c)
    studio.tabs.close(c.client_id)
    studio.post("disconnect", tab=tab, client_id=c.client_id)
    gate.set()
    assert studio.wait_idle(60)
    studio._worker._fn = orig
    assert c.client_id not in studio.views and not studio.errors
