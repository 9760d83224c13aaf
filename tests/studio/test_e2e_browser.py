"""End to end: the studio in headless Chromium, driven through its panel and its canvas.

Starts the studio on a free local port, creates a handle from the panel (vertex id + button) and
one by clicking the canvas at a vertex's projected position, moves a handle at two keyframes (by
typed offsets, and by dragging the transform gizmo's arrow on the canvas),
propagates, saves the spec and an export, and checks that ``meshseq edit`` replays the spec to
the same vertices.  A screenshot is kept in ``test-artifacts/``.

Chromium is the Debian one (``/usr/bin/chromium``, installed by ``scripts/install-system-deps.sh``
from ``make test``); ``playwright install`` is never run.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from browserhelpers import (CURRENT, UI_TIMEOUT_MS, WAIT_S, choose, chromium_path, click_button, fill_text, open_studio,
                            retry, set_input, wait_for)

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
#: the studio's propagated result, its export (.npz keeps float64) and a `meshseq edit` replay of
#: the saved spec agree to round-off: propagation depends on the spec only
REPLAY_ATOL = 1e-9

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture
def bar():
    from meshseq.datasets.twist_bar import twist_bar

    return twist_bar(frames=10, cross_divisions=4, length_divisions=10).replace(name="bar")


def screenshot_rgb(page) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def settled_screenshot(page, timeout: float = WAIT_S) -> np.ndarray:
    """A screenshot once the page has stopped changing (two in a row alike): the renderer has drawn
    the last scene update, however long that takes on a loaded machine."""
    t_end = time.monotonic() + timeout
    prev = screenshot_rgb(page)
    while True:
        page.wait_for_timeout(100)  # pacing between screenshots, not a wait for something
        cur = screenshot_rgb(page)
        if np.array_equal(cur, prev) or time.monotonic() > t_end:
            return cur
        prev = cur


def pixels_shown_by(page, node, threshold: float, at_least: int) -> tuple[np.ndarray, np.ndarray]:
    """``(shown, changed)``: a settled screenshot with scene ``node`` visible, and the mask of the 3-D
    view's pixels that change by more than ``threshold`` (RGB sum) once it is hidden (waits until at
    least ``at_least`` do).  ``node`` is made visible again; the panels' column is masked out (a swatch in
    a scrolled panel also "changes")."""
    shown = settled_screenshot(page)
    node.visible = False
    t_end = time.monotonic() + WAIT_S
    while True:  # until the page shows the node gone
        hidden = settled_screenshot(page)
        changed = np.abs(shown - hidden).sum(axis=2) > threshold
        if changed.sum() > at_least or time.monotonic() > t_end:
            break
    node.visible = True
    panel_left = page.get_by_text("meshseq studio", exact=True).first.bounding_box()["x"] - 40
    changed[:, int(panel_left):] = False
    return shown, changed


def find_up_arrow(page, studio, view=None) -> tuple[float, float]:
    """A pixel on the cone of the gizmo's up (green) arrow in ``page`` (the tab of ``view``; the
    studio's default tab without it).

    The gizmo's pixels are those that change when it is hidden; the green ones
    are the up arrow and its rotation arc, and the topmost is the arrow's tip.
    """
    view = view if view is not None else studio.view
    shown, changed = pixels_shown_by(page, view.gizmo, threshold=60, at_least=20)
    t_end = time.monotonic() + WAIT_S
    while time.monotonic() < t_end:  # until the page shows it back
        if (np.abs(settled_screenshot(page) - shown).sum(axis=2) > 60).sum() <= 20:
            break
    r, g, b = shown[..., 0], shown[..., 1], shown[..., 2]
    green = changed & (g > 170) & (g - r > 50) & (g - b > 35)
    ys, xs = np.nonzero(green)
    assert ys.size > 20, "the gizmo's up arrow is not on the screen"
    tip_y = ys.min()
    near_tip = ys < tip_y + 8
    return float(np.median(xs[near_tip])), float(tip_y + 5)


def project(client, X, width: int, height: int) -> tuple[float, float]:
    """Pixel of world point ``X`` in the client's view (viser camera: OpenCV axes, +z forward)."""
    from meshseq.rotations.quaternion import quat_wxyz_to_matrix

    cam = client.camera
    R = quat_wxyz_to_matrix(cam.wxyz)  # camera-to-world
    p = R.T @ (np.asarray(X, float) - np.asarray(cam.position, float))
    t = np.tan(cam.fov / 2)
    x = p[0] / p[2] / (t * width / height)
    y = p[1] / p[2] / t
    return (x + 1) / 2 * width, (y + 1) / 2 * height


def test_studio_in_chromium(bar, tmp_path, capfd):
    chromium_path()  # skips where Chromium is absent
    from playwright.sync_api import sync_playwright

    from meshseq import load, save
    from meshseq.cli.app import main as cli_main
    from meshseq.studio.app import Studio

    seq_path = tmp_path / "bar.npz"
    save(bar, seq_path)
    seq = load(seq_path)
    y = seq.vertices[0, :, 1]
    base_v = int(np.flatnonzero(np.isclose(y, y.min()))[0])

    studio = Studio(seq, port=0, workdir=tmp_path, input_name="bar.npz").start()
    s = studio.session
    CURRENT["studio"] = studio
    try:
        with sync_playwright() as pw:
            ctx, page = open_studio(pw, studio, tmp_path / "chromium-profile")
            try:

                # 1. a handle from the panel: rings around the vertex typed in
                choose(page, "Region", "rings", lambda: s.state.region_mode == "rings")
                fill_text(page, "Rings", "1", studio.view.g_rings)
                fill_text(page, "Vertex id", str(base_v), studio.view.g_vertex)
                fill_text(page, "Name", "base", studio.view.g_name)
                click_button(page, "Create handle")
                wait_for(lambda: "base" in s.state.handles, what="handle 'base'")
                assert base_v in s.state.handles["base"].ids

                # 2. a handle by a real click on the canvas, at the projected position of a top vertex
                choose(page, "Region", "sphere", lambda: s.state.region_mode == "sphere")
                fill_text(page, "Radius", "2.5e-1", studio.view.g_radius)  # scientific notation is a number
                wait_for(lambda: s.state.radius == 0.25, what="radius 0.25")
                fill_text(page, "Name", "", studio.view.g_name)
                client = next(iter(studio.server.get_clients().values()))
                canvas = page.locator("canvas[data-engine]").first  # the three.js canvas
                box = canvas.bounding_box()
                wait_for(lambda: client.camera.fov > 0, what="the camera state")
                V0 = seq.vertices[0]
                eye = np.asarray(client.camera.position)
                # a vertex in the upper part that the camera sees (the ray to it hits it first)
                upper = np.flatnonzero(y > y.min() + 0.75 * (y.max() - y.min()))
                visible = [v for v in upper if s.pick(eye, V0[v] - eye) is not None
                           and np.linalg.norm(V0[s.pick(eye, V0[v] - eye)] - V0[v]) < 1e-9]
                assert visible, "no visible vertex in the upper part of the bar"
                target = int(visible[len(visible) // 2])
                px, py = project(client, V0[target], box["width"], box["height"])
                assert 0 < px < box["width"] * 0.7 and 0 < py < box["height"], (px, py)
                page.mouse.click(box["x"] + px, box["y"] + py)
                wait_for(lambda: len(s.state.handles) == 2, what="a handle from the canvas click")
                tip = s.state.selected
                assert tip != "base"
                tip_ids = s.state.handles[tip].ids
                assert np.linalg.norm(V0[tip_ids] - V0[target], axis=1).min() < 0.3

                # 3. keyframe 3: move the tip by typed offsets (the gizmo's numeric twin)
                set_input(page, "Frame", 3, lambda: s.state.frame == 3)
                fill_text(page, "Offset", "0.3 0 1e-1", studio.view.g_offset)
                click_button(page, "Apply offset")
                wait_for(lambda: 3 in s.previews, what="keyframe 3 solved")
                c3 = s.previews[3][tip_ids].mean(0) - seq.vertices[3, tip_ids].mean(0)
                assert np.allclose(c3, [0.3, 0.0, 0.1], atol=2e-3)

                # 4. keyframe 7: a real drag of the gizmo's up arrow on the canvas
                set_input(page, "Frame", 7, lambda: s.state.frame == 7)
                wait_for(lambda: studio.view.gizmo_for == (tip, 7), what="the gizmo at frame 7")
                assert studio.wait_idle(WAIT_S)
                gx, gy = find_up_arrow(page, studio)
                page.mouse.move(gx, gy)
                page.mouse.down()
                for k in range(1, 16):
                    page.mouse.move(gx, gy - 3 * k)
                    page.wait_for_timeout(25)
                page.mouse.up()
                wait_for(lambda: 7 in s.previews and studio.wait_idle(1), what="keyframe 7 from the gizmo drag")
                t7 = s.state.keyframes[7][tip].translate
                assert t7[1] > 0.05 and abs(t7[1]) > 3 * max(abs(t7[0]), abs(t7[2])), t7
                assert s.state.keyframe_frames() == [3, 7]
                page.get_by_text(re.compile(r"keyframes: \[3\] \*?\*?\[?7")).first.wait_for(timeout=UI_TIMEOUT_MS)

                # 5. remove and re-add a keyframe, then propagate and play
                set_input(page, "Frame", 5, lambda: s.state.frame == 5)
                fill_text(page, "Offset", "0.05 0 0", studio.view.g_offset)
                click_button(page, "Apply offset")
                wait_for(lambda: s.state.keyframe_frames() == [3, 5, 7], what="keyframe 5")
                click_button(page, "Remove keyframe")
                wait_for(lambda: s.state.keyframe_frames() == [3, 7], what="keyframe 5 removed")
                click_button(page, "Propagate")
                wait_for(lambda: s.edited is not None and not s.state.result_stale, timeout=300, what="propagation")
                wait_for(lambda: s.state.playing, what="playback after propagate")
                f0 = s.state.frame
                wait_for(lambda: s.state.frame != f0, what="the frame to advance while playing")
                click_button(page, "Play / pause")
                wait_for(lambda: not s.state.playing, what="pause")

                # 6. overlay view, screenshot
                choose(page, "View", "overlay", lambda: s.state.view == "overlay")
                set_input(page, "Frame", 3, lambda: s.state.frame == 3)
                assert studio.wait_idle(WAIT_S)
                settled_screenshot(page)
                ARTIFACTS.mkdir(exist_ok=True)
                page.screenshot(path=str(ARTIFACTS / "studio_e2e.png"))

                # 7. save the spec and export, through the panel
                fill_text(page, "Spec file", "edit.toml", studio.view.g_spec_path)
                click_button(page, "Save spec")
                fill_text(page, "Export file", "edited.npz", studio.view.g_export_path)
                click_button(page, "Export")
                wait_for(lambda: (tmp_path / "edited.npz").exists() and (tmp_path / "edit.toml").exists(),
                         what="spec and export files")
                assert studio.wait_idle(WAIT_S)
                # playing moved the gizmo every frame: none of that may have edited anything
                assert s.state.keyframe_frames() == [3, 7] and not s.state.result_stale
                edited = s.edited.vertices.copy()
                spec_before = s.to_spec()

                # 8. sketch two path points by clicking the ground (not applied), then load the spec back
                box = page.get_by_label("Sketch path (click the ground)")
                header = page.get_by_text("Footprints & path", exact=True)
                # open the folder: click its header only while the box is not shown (a second click on an
                # opening folder would close it again); then tick the box until the server has it
                retry(lambda: header.click(timeout=15_000), box.is_visible, what="the folder open")
                retry(lambda: box.click(timeout=15_000) if box.is_visible() else None,
                      lambda: studio.view.g_sketch.value, what="sketch mode", attempt_s=5.0)
                canvas = page.locator("canvas[data-engine]").first.bounding_box()
                for fx, fy in ((0.15, 0.9), (0.3, 0.85)):
                    page.mouse.click(canvas["x"] + fx * canvas["width"], canvas["y"] + fy * canvas["height"])
                wait_for(lambda: len(s.state.path_points) == 2, what="two sketched path points")
                ground = s.ground_height()
                assert all(abs(p[1] - ground) < 1e-9 for p in s.state.path_points)
                click_button(page, "Load spec")
                wait_for(lambda: s.state.status.startswith("loaded spec edit.toml"), what="the spec loaded back")
                assert studio.wait_idle(WAIT_S)
                assert s.to_spec() == spec_before and s.state.keyframe_frames() == [3, 7]
                # the same edit: its propagated result still holds and is kept
                assert s.edited is not None and not s.state.result_stale
                assert np.array_equal(s.edited.vertices, edited)
                assert not studio.errors, studio.errors
            finally:
                ctx.close()
    finally:
        studio.stop()

    # the saved spec replays with `meshseq edit` to the same result.  The command runs in this
    # process, on the library the studio used: a child process would import the source files as
    # they are at replay time, and a tree edited while the suite runs then replays with other code.
    out = tmp_path / "replay.npz"
    code = cli_main(["-q", "edit", str(seq_path), str(tmp_path / "edit.toml"), "-o", str(out)])
    assert code == 0, capfd.readouterr().err
    replay = load(out).vertices
    exported = load(tmp_path / "edited.npz").vertices
    d_export = float(np.abs(exported - edited).max())
    d_replay = float(np.abs(replay - edited).max())
    assert d_export <= REPLAY_ATOL, f"export differs from the studio's result by {d_export:.3g}"
    assert d_replay <= REPLAY_ATOL, f"meshseq edit replay differs from the studio's result by {d_replay:.3g}"
    moved = np.linalg.norm(edited - seq.vertices, axis=2).max()
    assert moved > 0.1  # the edit did something
