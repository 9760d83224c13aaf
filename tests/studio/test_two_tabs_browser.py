"""Two Chromium tabs on one studio.

Each tab has its own frame, selection and typed text; an edit made in one shows in the other at
the other's frame; undo in the other undoes it in both, and both say so; a tab opened late gets the
edit and a fresh view; tabs closed and reopened leave nothing behind.  One drag owns the gizmo:
while the first tab drags, the second's drag is refused (it is told so) and the keyframe is the
first's drag only.  Every step waits on state (the server's values, the page's elements), never on
the clock.
"""

from __future__ import annotations

import gc

import numpy as np
import pytest
from browserhelpers import (CURRENT, UI_TIMEOUT_MS, WAIT_S, chromium_path, choose, click_button, fill_text,
                            open_studio, open_tab, row_inputs, set_input, view_of, wait_for)

from studio.test_e2e_browser import find_up_arrow

pytestmark = pytest.mark.browser


@pytest.fixture
def bar():
    from meshseq.datasets.twist_bar import twist_bar

    return twist_bar(frames=6, cross_divisions=4, length_divisions=8)


def _studio(bar, tmp_path):
    from meshseq.studio.app import Studio

    y = bar.vertices[0, :, 1]
    studio = Studio(bar, port=0, workdir=tmp_path).start()
    studio.post("region", mode="rings", rings="1")
    studio.post("create_handle", vertex=str(int(np.argmin(y))), name="base")
    studio.post("create_handle", vertex=str(int(np.argmax(y))), name="tip")
    assert studio.wait_idle(WAIT_S) and not studio.errors, studio.errors
    return studio


def key(page, combo):
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # no field focused
    page.keyboard.press(combo)


def test_two_tabs_have_their_own_frame_selection_and_text_and_share_the_edit(bar, tmp_path):
    chromium_path()
    from playwright.sync_api import sync_playwright

    from meshseq.studio.view import StudioView

    studio = _studio(bar, tmp_path)
    s = studio.session
    CURRENT["studio"] = studio
    try:
        with sync_playwright() as pw:
            before = set()
            ctx, a = open_studio(pw, studio, tmp_path / "profile")
            try:
                va = view_of(studio, before)
                b, vb = open_tab(ctx, studio)  # a second tab of the same browser
                # the first tab took over what the script set up (tip selected); the second starts fresh
                assert va.tab.selected == "tip" and (vb.tab.frame, vb.tab.selected) == (0, None)
                # frame: A scrubs to 3, B stays at 0 (its slider too)
                set_input(a, "Frame", 3, lambda: va.tab.frame == 3)
                assert vb.tab.frame == 0 and vb.g_frame.value == 0
                assert row_inputs(b, "Frame").first.input_value() == "0"
                # selection: B picks the base, A keeps the tip
                choose(b, "Handle", "base", lambda: vb.tab.selected == "base")
                assert va.tab.selected == "tip" and va.g_handle.value == "tip"
                # typed text: A types an offset; B's field does not change
                fill_text(a, "Offset", "0.3 0 0", va.g_offset)
                assert vb.g_offset.value == "0 0 0" and row_inputs(b, "Offset").first.input_value() == "0 0 0"
                # A applies it: the keyframe is at A's frame, on A's handle
                click_button(a, "Apply offset")
                wait_for(lambda: 3 in s.state.keyframes and studio.wait_idle(1) and 3 in s.previews,
                         what="A's keyframe at frame 3")
                assert np.allclose(s.state.keyframes[3]["tip"].translate, [0.3, 0, 0])
                assert list(s.state.keyframes) == [3] and vb.tab.frame == 0
                # B sees the edit: its keyframe button, the status, and at frame 3 the edited mesh
                b.get_by_text("another tab", exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)
                b.get_by_role("radio", name="3", exact=True).or_(
                    b.get_by_role("button", name="3", exact=True)).first.click()
                wait_for(lambda: vb.tab.frame == 3, what="B at frame 3 from its keyframe button")
                wait_for(lambda: np.allclose(vb.m_edited.vertices, s.previews[3], atol=1e-5),
                         what="B shows A's edit at frame 3")
                assert not np.allclose(s.previews[3], bar.vertices[3], atol=1e-3)
                # undo in B (its keys): gone in both, and both say what was undone
                key(b, "Control+z")
                wait_for(lambda: not s.state.keyframes and studio.wait_idle(1), what="B's undo")
                for page in (a, b):
                    page.get_by_text("undid move handle", exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)
                wait_for(lambda: np.allclose(va.m_edited.vertices, bar.vertices[3], atol=1e-6)
                         and np.allclose(vb.m_edited.vertices, bar.vertices[3], atol=1e-6),
                         what="both tabs show the original at frame 3")
                assert va.tab.selected == "tip" and vb.tab.selected == "base"
                # a late tab: the edit (handles) and a fresh view
                c, vc = open_tab(ctx, studio)
                assert (vc.tab.frame, vc.tab.selected) == (0, None)
                c.get_by_text("base", exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)
                assert vc.g_handle.options == ("(none)", "base", "tip")
                c.close()
                wait_for(lambda: len(studio.views) == 2 and len(studio.tabs) == 2, what="the late tab to go")
                # close / reopen cycles: nothing grows
                gc.collect()
                n_views = sum(isinstance(o, StudioView) for o in gc.get_objects())
                handlers = {k: len(v) for k, v in studio.server._websock_server._incoming_handlers.items()}
                for _ in range(4):
                    c, vc = open_tab(ctx, studio)
                    set_input(c, "Frame", 2, lambda vc=vc: vc.tab.frame == 2)
                    c.close()
                    wait_for(lambda: len(studio.views) == 2 and len(studio.tabs) == 2
                             and len(studio.server.get_clients()) == 2, what="the reopened tab to go")
                assert studio.wait_idle(WAIT_S)
                gc.collect()
                assert sum(isinstance(o, StudioView) for o in gc.get_objects()) <= n_views
                assert {k: len(v) for k, v in studio.server._websock_server._incoming_handlers.items()} == handlers
                assert (va.tab.frame, vb.tab.frame) == (3, 3)
            finally:
                ctx.close()
        wait_for(lambda: not studio.views and not len(studio.tabs), what="every tab closed")
        assert not studio.errors, studio.errors
    finally:
        CURRENT.pop("studio", None)
        studio.stop()


def test_one_drag_owns_the_gizmo_across_two_tabs(bar, tmp_path):
    chromium_path()
    from playwright.sync_api import sync_playwright

    studio = _studio(bar, tmp_path)
    s = studio.session
    CURRENT["studio"] = studio
    studio.post("frame", frame=3)
    assert studio.wait_idle(WAIT_S)
    try:
        with sync_playwright() as pw:
            ctx_a, a = open_studio(pw, studio, tmp_path / "profile-a")
            va = studio.view
            before = set(studio.server.get_clients())
            ctx_b, b = open_studio(pw, studio, tmp_path / "profile-b")
            vb = view_of(studio, before)
            try:
                # B starts fresh: it selects the tip and goes to frame 3 too
                vb.post("select", name="tip")
                vb.post("frame", key="frame", frame=3)
                wait_for(lambda: s.solver_ready and va.gizmo_for == ("tip", 3) and vb.gizmo_for == ("tip", 3),
                         what="the gizmo on the tip in both tabs")
                ax, ay = find_up_arrow(a, studio, va)
                # tab A grabs the gizmo and moves it a little
                a.mouse.move(ax, ay)
                a.mouse.down()
                for k in range(1, 6):
                    a.mouse.move(ax, ay - 4 * k)
                wait_for(lambda: va.drag is not None and 3 in s.state.keyframes, what="tab A's drag")
                assert studio.owner.view is va
                # B's gizmo follows A's drag (B shows the same frame and handle): find it where it is now
                wait_for(lambda: studio.wait_idle(1) and np.allclose(
                    vb.gizmo.position, s.handle_centroid("tip", 3), atol=1e-9), what="B's gizmo on A's pose")
                bx, by = find_up_arrow(b, studio, vb)
                # tab B tries to drag the gizmo far meanwhile: refused, and told (the notice is shown
                # for a few seconds of the page's time: looked for right after the press)
                b.mouse.move(bx, by)
                b.mouse.down()
                b.get_by_text("The gizmo is being dragged in another tab").first.wait_for(timeout=UI_TIMEOUT_MS)
                for k in range(1, 6):
                    b.mouse.move(bx, by - 30 * k)
                b.mouse.up()
                assert studio.owner.view is va and vb.drag is None  # A still owns it
                a.mouse.move(ax, ay - 24)
                a.mouse.up()
                wait_for(lambda: va.drag is None and studio.owner.view is None and studio.wait_idle(1),
                         what="tab A's release")
                t = s.state.keyframes[3]["tip"].translate.copy()
                assert t[1] > 0.0  # A's drag upwards made the keyframe
                # and B's far drag never reached it: a fresh drag by B now is accepted and moves further
                bx, by = find_up_arrow(b, studio, vb)
                b.mouse.move(bx, by)
                b.mouse.down()
                for k in range(1, 6):
                    b.mouse.move(bx, by - 12 * k)
                b.mouse.up()
                wait_for(lambda: vb.drag is None and studio.wait_idle(1)
                         and s.state.keyframes[3]["tip"].translate[1] > t[1] + 1e-6, what="tab B's own drag")
            finally:
                ctx_b.close()
                ctx_a.close()
        assert not studio.errors, studio.errors
    finally:
        CURRENT.pop("studio", None)
        studio.stop()
