"""The studio against a hostile web page and a tokenless browser, in headless Chromium.

One Chromium profile opens the studio's URL (with its token; the page sets its cookie), then
visits a page served from a second origin — another port of this machine (same *site*, so
the browser sends the studio's cookie along) and ``localhost`` under another port — whose
script opens the studio's websocket (with and without the token it might have stolen) and
fetches its page.  A second, fresh profile opens the studio without the token.  Neither gets
a message, a scene or a page; the legitimate tab keeps working throughout (the control).
"""

from __future__ import annotations

import http.server
import json
import threading

import numpy as np
import pytest

from browserhelpers import CHROMIUM_ARGS, UI_TIMEOUT_MS, chromium_path, open_studio, wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]

HOSTILE_JS = """
async (args) => {
  const out = {events: [], bytes: 0, fetch: null};
  const tryWs = (url) => new Promise((resolve) => {
    let ws;
    try { ws = new WebSocket(url, [args.protocol]); } catch (e) { out.events.push(url + ' throw'); resolve(); return; }
    ws.binaryType = 'arraybuffer';
    ws.onopen = () => out.events.push(url + ' open');
    ws.onmessage = (m) => { out.bytes += (m.data.byteLength || m.data.length || 0); out.events.push(url + ' message'); };
    ws.onerror = () => out.events.push(url + ' error');
    ws.onclose = () => { out.events.push(url + ' close'); resolve(); };
    setTimeout(() => { try { ws.close(); } catch (e) {} resolve(); }, args.wait_ms);
  });
  for (const url of args.urls) { await tryWs(url); }
  try {
    const r = await fetch(args.page, {credentials: 'include'});
    out.fetch = 'status ' + r.status + ' ' + (await r.text()).length;
  } catch (e) { out.fetch = 'blocked'; }
  return out;
}
"""


class _Hostile(http.server.BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802 -- http.server's name
        body = b"<html><body>an unrelated site</body></html>"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *a):
        pass


@pytest.fixture
def hostile_server():
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Hostile)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield srv.server_address[1]
    srv.shutdown()
    srv.server_close()


def test_hostile_origin_and_tokenless_client_get_nothing(tmp_path, hostile_server):
    chromium = chromium_path()
    import viser
    from playwright.sync_api import sync_playwright

    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    seq = twist_bar(frames=6, cross_divisions=4, length_divisions=6)
    studio = Studio(seq, port=0, workdir=tmp_path).start()
    s = studio.session
    port, tok = studio.port, studio.token
    try:
        with sync_playwright() as pw:
            ctx, page = open_studio(pw, studio, tmp_path / "profile", 1000, 700)
            try:
                assert any(c["name"] == f"meshseq_studio_{port}" for c in ctx.cookies())
                studio.post("create_handle", vertex=0, name="mine")
                assert studio.wait_idle(30)
                spec_before = s.to_spec()
                refused = studio.guard.refused

                evil = ctx.new_page()
                urls = [f"ws://127.0.0.1:{port}", f"ws://127.0.0.1:{port}/?token={tok}",
                        f"ws://localhost:{port}/?token={tok}"]
                args = {"urls": urls, "page": f"http://127.0.0.1:{port}/?token={tok}",
                        "protocol": f"viser-v{viser.__version__}", "wait_ms": 4000}
                results = {}
                for origin in (f"http://127.0.0.1:{hostile_server}", f"http://localhost:{hostile_server}"):
                    evil.goto(origin + "/evil.html")
                    results[origin] = evil.evaluate(HOSTILE_JS, args)
                for origin, out in results.items():
                    assert out["bytes"] == 0, (origin, out)
                    assert not any(e.endswith(" open") or e.endswith(" message") for e in out["events"]), (origin, out)
                    # the page is not readable cross-origin (no CORS), whatever the server answers
                    assert out["fetch"] == "blocked", (origin, out)
                assert studio.guard.refused >= refused + 2 * len(urls)
                assert len(studio.server.get_clients()) == 1
                evil.close()

                # a second browser profile without the token: the page is refused, no websocket opens
                ctx2 = pw.chromium.launch_persistent_context(
                    str(tmp_path / "profile2"), executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
                try:
                    p2 = ctx2.pages[0] if ctx2.pages else ctx2.new_page()
                    resp = p2.goto(f"http://127.0.0.1:{port}/")
                    assert resp.status == 403 and "access token" in p2.content()
                    assert p2.locator("canvas").count() == 0
                    out = p2.evaluate(HOSTILE_JS, {**args, "urls": [f"ws://127.0.0.1:{port}"], "wait_ms": 3000})
                    assert out["bytes"] == 0 and not any(e.endswith(" open") for e in out["events"]), out
                finally:
                    ctx2.close()
                assert len(studio.server.get_clients()) == 1

                # the control: the legitimate tab still drives the studio
                page.get_by_role("button", name="Delete handle", exact=True).click()
                wait_for(lambda: "mine" not in s.state.handles, what="the legitimate tab's delete")
                assert spec_before["handles"] == {"mine": spec_before["handles"]["mine"]}
                assert not studio.errors, studio.errors
            finally:
                ctx.close()
    finally:
        studio.stop()


def test_handle_name_cannot_read_server_images(tmp_path):
    """A spec with a handle named like a markdown image: the panel shows the text; no file is read."""
    chromium = chromium_path()
    from playwright.sync_api import sync_playwright

    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    secret = tmp_path.parent / f"{tmp_path.name}_secret.png"
    from PIL import Image

    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(secret)
    seq = twist_bar(frames=4, cross_divisions=3, length_divisions=4)
    name = f"![x]({secret})"
    spec = {"version": 1, "handles": {name: {"vertices": [0, 1]}}, "keyframes": []}
    work = tmp_path / "work"
    work.mkdir()
    (work / "s.json").write_text(json.dumps(spec))
    studio = Studio(seq, port=0, workdir=work).start()
    try:
        from tabhelpers import fake_tab

        fake_tab(studio)  # a tab before the browser's: its panel is checked on the server too
        studio.post("load_spec", path="s.json")
        assert studio.wait_idle(30) and not studio.errors, studio.errors
        assert "data:image" not in studio.view.g_handles._markdown and "data:image" not in studio.view.g_status._markdown
        with sync_playwright() as pw:
            ctx = pw.chromium.launch_persistent_context(
                str(tmp_path / "profile"), executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
            try:
                page = ctx.pages[0] if ctx.pages else ctx.new_page()
                page.goto(studio.url)
                page.get_by_text(name, exact=False).first.wait_for(timeout=UI_TIMEOUT_MS)
                # viser's own images (its logo) are SVG; the image read from the server would be a PNG
                srcs = page.locator("img").evaluate_all("els => els.map(e => e.src.slice(0, 22))")
                assert not [x for x in srcs if x.startswith("data:image/png")], srcs
            finally:
                ctx.close()
    finally:
        studio.stop()
