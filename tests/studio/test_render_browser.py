"""The edited mesh is lit in headless Chromium (issue #16: it drew almost black), single-sampled in software GL.

viser's default lights are two directional lights from straight above and below; with its
environment map off (the studio turns it off: it made software-rendered frames 4x slower) a face
seen from the side got no light.  The mesh's pixels are those that change when it is hidden;
their brightness is measured against the mesh's own colour.  Waits are on the page (a screenshot
that stops changing), never a fixed time.
"""

from __future__ import annotations


import numpy as np
import pytest

from browserhelpers import chromium_path, open_studio
from studio.test_e2e_browser import pixels_shown_by

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def mesh_pixels(page, studio) -> np.ndarray:
    """RGB (k, 3) of the 3-D view's pixels that change when the edited mesh is hidden."""
    shown, changed = pixels_shown_by(page, studio.view.m_edited, threshold=30, at_least=500)
    return shown[changed]


#: the 3-D view's WebGL context as the page made it: renderer, multisampling, the page script's verdict
CONTEXT = """() => { const c = document.querySelector('canvas[data-engine]');
  const gl = c.getContext('webgl2') || c.getContext('webgl');
  const e = gl.getExtension('WEBGL_debug_renderer_info');
  return {renderer: String(gl.getParameter(e ? e.UNMASKED_RENDERER_WEBGL : gl.RENDERER)),
          antialias: gl.getContextAttributes().antialias, samples: gl.getParameter(gl.SAMPLES),
          preserve: gl.getContextAttributes().preserveDrawingBuffer,
          single: !!window.__meshseqSingleSampled, probed: window.__meshseqRenderer || null}; }"""


def test_the_edited_mesh_is_lit_from_the_side(tmp_path):
    chromium_path()  # skips where Chromium is absent
    from playwright.sync_api import sync_playwright

    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio
    from meshseq.studio.view import EDITED_COLOR

    seq = twist_bar(frames=6, cross_divisions=6, length_divisions=12)
    studio = Studio(seq, port=0, workdir=tmp_path).start()
    try:
        with sync_playwright() as pw:
            ctx, page = open_studio(pw, studio, tmp_path / "profile")
            try:
                px = mesh_pixels(page, studio)
                gl = page.evaluate(CONTEXT)
            finally:
                ctx.close()
    finally:
        studio.stop()
    assert px.shape[0] > 2000, px.shape  # the bar covers a good part of the view
    lum = px @ np.array([0.2126, 0.7152, 0.0722]) / 255
    own = np.array(EDITED_COLOR) @ np.array([0.2126, 0.7152, 0.0722]) / 255
    # most of what the camera sees of the bar are its sides: they must show the mesh's colour, not black
    assert np.percentile(lum, 10) > 0.35 * own, (np.percentile(lum, [10, 50, 90]), own)
    assert np.median(lum) > 0.6 * own, (np.percentile(lum, [10, 50, 90]), own)
    # and drawn as the page script asked (single-sampled in software GL)
    check_context(gl)


def check_context(gl: dict) -> None:
    """The studio's page script (meshseq.studio.page) asked a software renderer (SwiftShader here) for
    no multisampling, and only such a renderer; viser's drawing buffer stays preserved."""
    import re

    from meshseq.studio.page import SOFTWARE_GL

    software = re.search(SOFTWARE_GL, gl["renderer"], re.IGNORECASE) is not None
    assert gl["probed"] == gl["renderer"], gl  # the script ran before viser made its context
    assert gl["single"] is software and gl["antialias"] is (not software), gl
    if software:
        assert gl["samples"] == 0, gl
    assert gl["preserve"] is True, gl
