"""The animator's basics in headless Chromium: keys, keyframe buttons, undo/redo, influence, numbers as typed.

Every step waits on the studio's state (never on a fixed time), so the test holds under CPU load.
"""

from __future__ import annotations

import numpy as np
import pytest

from browserhelpers import CURRENT, UI_TIMEOUT_MS, chromium_path, click_button, fill_text, open_studio, retry, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_keys_keyframe_buttons_undo_and_numbers(tmp_path):
    chromium_path()  # skips where Chromium is absent
    from playwright.sync_api import sync_playwright

    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    seq = twist_bar(frames=10, cross_divisions=4, length_divisions=10)
    y = seq.vertices[0, :, 1]
    studio = Studio(seq, port=0, workdir=tmp_path).start()
    s = studio.session
    CURRENT["studio"] = studio
    try:
        studio.post("create_handle", vertex=str(int(np.argmin(y))), name="base")
        studio.post("create_handle", vertex=str(int(np.argmax(y))), name="tip")
        studio.post("drag", name="tip", frame=3, translate="0.2 0 0", rotation="0 0 0", final=True)
        assert studio.wait_idle(120) and not studio.errors, studio.errors
        spec_one = s.to_spec()
        studio.post("drag", name="tip", frame=7, translate="0 0.1 0", rotation="0 0 0", final=True)
        assert studio.wait_idle(120) and s.state.keyframe_frames() == [3, 7]
        spec_two = s.to_spec()
        with sync_playwright() as pw:
            ctx, page = open_studio(pw, studio, tmp_path / "profile")
            try:

                # the keyframe buttons jump
                page.get_by_role("radio", name="7", exact=True).or_(
                    page.get_by_role("button", name="7", exact=True)).first.click()
                wait_for(lambda: s.state.frame == 7, what="frame 7 from its keyframe button")

                def key(combo, cond, what):
                    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # no field focused
                    page.keyboard.press(combo)
                    wait_for(cond, what=what, timeout=60)

                key("ArrowDown", lambda: s.state.frame == 3, "↓: the previous keyframe")
                key("ArrowRight", lambda: s.state.frame == 4, "→: the next frame")
                key("ArrowUp", lambda: s.state.frame == 7, "↑: the next keyframe")
                key("ArrowLeft", lambda: s.state.frame == 6, "←: the previous frame")
                key("Space", lambda: s.state.playing, "space: play")
                key("Space", lambda: not s.state.playing, "space: pause")
                # undo / redo from the keyboard, consistent with the spec Save writes
                key("Control+z", lambda: s.state.keyframe_frames() == [3], "Ctrl-Z: undo keyframe 7")
                assert s.to_spec() == spec_one
                key("Control+Shift+z", lambda: s.state.keyframe_frames() == [3, 7], "Ctrl-Shift-Z: redo")
                assert s.to_spec() == spec_two
                # F points this tab's camera at the selection
                client = next(iter(studio.server.get_clients().values()))
                before = np.asarray(client.camera.look_at, float)
                c = s.display_vertices(s.state.frame)[s.state.handles["tip"].ids].mean(0)
                key("f", lambda: np.allclose(client.camera.look_at, c, atol=1e-3), "F: frame the selection")
                assert not np.allclose(before, c, atol=1e-3)
                # Esc deselects: no gizmo
                key("Escape", lambda: s.state.selected is None and not studio.view.gizmo.visible, "Esc: deselect")

                # the influence interval of a keyframe, typed and set from the panel; undone with Ctrl-Z
                retry(lambda: page.get_by_role("radio", name="7", exact=True).or_(
                          page.get_by_role("button", name="7", exact=True)).first.click(),
                      lambda: s.state.frame == 7, what="frame 7 from its keyframe button")
                fill_text(page, "Influence", "5 9", studio.view.g_influence)
                retry(lambda: click_button(page, "Set influence"), lambda: s.state.influence == {7: (5, 9)},
                      what="keyframe 7 acts on frames 5-9")
                page.get_by_text("[7: 5–9]", exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)  # the strip
                assert s.to_spec()["keyframes"][1]["influence"] == [5, 9]
                key("Control+z", lambda: s.state.influence == {}, "Ctrl-Z: undo the influence")
                assert s.to_spec() == spec_two

                # numbers as typed: scientific notation accepted, garbage refused on the status line
                fill_text(page, "Radius", "1e-3", studio.view.g_radius)
                wait_for(lambda: s.state.radius == 1e-3, what="radius 1e-3")
                fill_text(page, "Radius", "1308x", studio.view.g_radius)
                page.get_by_text("radius: expected a number", exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)
                assert s.state.radius == 1e-3
                studio.errors.clear()
            finally:
                ctx.close()
    finally:
        studio.stop()
