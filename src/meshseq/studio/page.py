"""The studio's additions to viser's page: one script, put into the HTML the server sends.

viser's page (a single ``index.html`` with its scripts inlined) asks WebGL for a multisampled
drawing buffer (three.js' ``antialias``).  On a GPU that costs little; in software GL (Chromium's
SwiftShader, Mesa's llvmpipe: a browser without a GPU, a remote desktop, a headless test) every
sample is shaded and resolved on the CPU, and the studio's mesh costs several times as much per
frame (``docs/studio.md``, *What limits the event rate*; ``benchmarks/bench_studio.py``, the WebGL
context rows).  :data:`PAGE_SCRIPT` asks for no multisampling when, and only when, the page's
WebGL renderer is a software one; a GPU keeps viser's antialiased drawing.  Nothing else of the
page changes (the drawing buffer is still preserved: viser's screenshot button reads it).

:func:`with_page_script` applies it to the page's HTTP response (gzip or not); the server's
request hook (:meth:`meshseq.studio.guard.Guard.wrap`) calls it for every page it lets through.
"""

from __future__ import annotations

import dataclasses
import gzip
import re

__all__ = ["PAGE_SCRIPT", "SOFTWARE_GL", "with_page_script"]

#: WebGL renderer names (``UNMASKED_RENDERER_WEBGL``) of software rasterizers
SOFTWARE_GL = "SwiftShader|llvmpipe|softpipe|Software Rasterizer|Microsoft Basic Render"

PAGE_SCRIPT = """<script>/* meshseq studio: software WebGL draws every sample of a multisampled
frame on the CPU; ask such a renderer for a single-sampled drawing buffer */
(function () {
  try {
    const probe = document.createElement('canvas').getContext('webgl2') ||
      document.createElement('canvas').getContext('webgl');
    if (!probe) return;
    const info = probe.getExtension('WEBGL_debug_renderer_info');
    const name = String(probe.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : probe.RENDERER));
    const lose = probe.getExtension('WEBGL_lose_context');
    if (lose) lose.loseContext();
    window.__meshseqRenderer = name;
    if (!/%s/i.test(name)) return;
    window.__meshseqSingleSampled = true;
    const getContext = HTMLCanvasElement.prototype.getContext;
    HTMLCanvasElement.prototype.getContext = function (type, attrs) {
      if (type === 'webgl2' || type === 'webgl') attrs = Object.assign({}, attrs || {}, {antialias: false});
      return getContext.call(this, type, attrs);
    };
  } catch (e) { /* the page works as viser made it */ }
})();</script>""" % SOFTWARE_GL

_HEAD = re.compile(rb"<head[^>]*>", re.IGNORECASE)
_cache: dict[tuple[int, bytes], bytes] = {}


def _inject(html: bytes) -> bytes:
    m = _HEAD.search(html)
    at = m.end() if m else 0
    return html[:at] + PAGE_SCRIPT.encode() + html[at:]


def with_page_script(response):
    """``response`` (a ``websockets`` HTTP response) with :data:`PAGE_SCRIPT` at the top of its
    ``<head>`` when it is an HTML page (200, ``text/html``); anything else unchanged."""
    h = response.headers
    if response.status_code != 200 or not h.get("Content-Type", "").startswith("text/html"):
        return response
    gz = h.get("Content-Encoding", "identity") == "gzip"
    key = (int(gz), bytes(response.body))
    body = _cache.get(key)
    if body is None:
        html = gzip.decompress(response.body) if gz else bytes(response.body)
        body = _inject(html)
        body = gzip.compress(body, mtime=0) if gz else body
        _cache.clear()  # one page per process; keep only the latest
        _cache[key] = body
    del h["Content-Length"]  # websockets' Headers add a value on assignment
    h["Content-Length"] = str(len(body))
    return dataclasses.replace(response, body=body)
