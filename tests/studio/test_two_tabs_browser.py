"""Two Chromium tabs on one studio: one drag owns the gizmo.  While the first tab drags, the
second tab's drag is refused (it is told so) and the keyframe is the first tab's drag only."""

from __future__ import annotations

import numpy as np
import pytest
from browserhelpers import CURRENT, UI_TIMEOUT_MS, WAIT_S, chromium_path, open_studio, wait_for

from studio.test_e2e_browser import find_up_arrow

pytestmark = pytest.mark.browser


@pytest.fixture
def bar():
    from meshseq.datasets.twist_bar import twist_bar

    return twist_bar(frames=6, cross_divisions=4, length_divisions=8)


def test_one_drag_owns_the_gizmo_across_two_tabs(bar, tmp_path):
    chromium_path()
    from playwright.sync_api import sync_playwright

    from meshseq.studio.app import Studio

    y = bar.vertices[0, :, 1]
    studio = Studio(bar, port=0, workdir=tmp_path).start()
    s = studio.session
    CURRENT["studio"] = studio
    try:
        studio.post("region", mode="rings", rings="1")
        studio.post("create_handle", vertex=str(int(np.argmin(y))), name="base")
        studio.post("create_handle", vertex=str(int(np.argmax(y))), name="tip")
        studio.post("frame", frame=3)
        assert studio.wait_idle(WAIT_S)
        wait_for(lambda: s.solver_ready and studio.view.gizmo_for == ("tip", 3), what="the gizmo on the tip")
        with sync_playwright() as pw:
            ctx_a, a = open_studio(pw, studio, tmp_path / "profile-a")
            ctx_b, b = open_studio(pw, studio, tmp_path / "profile-b")
            try:
                ax, ay = find_up_arrow(a, studio)
                bx, by = find_up_arrow(b, studio)  # same initial camera and size: the same place
                # tab A grabs the gizmo and moves it a little
                a.mouse.move(ax, ay)
                a.mouse.down()
                for k in range(1, 6):
                    a.mouse.move(ax, ay - 4 * k)
                wait_for(lambda: studio.view.drag is not None and 3 in s.state.keyframes, what="tab A's drag")
                owner = studio.view.drag_client
                # tab B tries to drag the gizmo far meanwhile: refused, and told
                b.mouse.move(bx, by)
                b.mouse.down()
                for k in range(1, 6):
                    b.mouse.move(bx, by - 30 * k)
                b.mouse.up()
                b.get_by_text("The gizmo is being dragged in another tab").first.wait_for(timeout=UI_TIMEOUT_MS)
                assert studio.view.drag_client == owner  # A still owns it
                a.mouse.move(ax, ay - 24)
                a.mouse.up()
                wait_for(lambda: studio.view.drag is None and studio.wait_idle(1), what="tab A's release")
                t = s.state.keyframes[3]["tip"].translate.copy()
                assert t[1] > 0.0  # A's drag upwards made the keyframe
                # and B's far drag never reached it: a fresh drag by B now is accepted and moves further
                bx, by = find_up_arrow(b, studio)
                b.mouse.move(bx, by)
                b.mouse.down()
                for k in range(1, 6):
                    b.mouse.move(bx, by - 12 * k)
                b.mouse.up()
                wait_for(lambda: studio.view.drag is None and studio.wait_idle(1)
                         and s.state.keyframes[3]["tip"].translate[1] > t[1] + 1e-6, what="tab B's own drag")
            finally:
                ctx_b.close()
                ctx_a.close()
        assert not studio.errors, studio.errors
    finally:
        CURRENT.pop("studio", None)
        studio.stop()
