"""Paths, escaping, numbers and the server's access checks, without a browser.

The checks on the server are exercised with real HTTP requests and websocket handshakes
(``urllib`` and the ``websockets`` client), each refused case beside an accepted control, so
a guard that refuses everything fails here too.
"""

from __future__ import annotations

import os
import re
import urllib.error
import urllib.request

import numpy as np
import pytest

from meshseq.errors import UsageError
from meshseq.studio.safety import md_escape, parse_number, parse_vector, resolve_in


# -- paths ---------------------------------------------------------------------------
def test_paths_stay_in_the_work_folder(tmp_path):
    work = tmp_path / "work"
    (work / "sub").mkdir(parents=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    (work / "out_link").symlink_to(outside, target_is_directory=True)
    (work / "file_link.toml").symlink_to(outside / "x.toml")
    assert resolve_in(work, "a.toml") == (work / "a.toml").resolve()
    assert resolve_in(work, " sub/b.toml ") == (work / "sub" / "b.toml").resolve()
    assert resolve_in(work, "./sub/./c.toml") == (work / "sub" / "c.toml").resolve()
    for bad, why in [
        ("../x.toml", "'..'"), ("sub/../../x.toml", "'..'"), (str(outside / "x.toml"), "absolute"),
        ("/etc/passwd", "absolute"), ("~/x.toml", "absolute"), ("out_link/x.toml", "outside"),
        ("file_link.toml", "outside"), ("", "nothing"), (".", "nothing"), ("missing/x.toml", "does not exist"),
        ("a\x00b", "NUL"),
    ]:
        with pytest.raises(UsageError, match=re.escape(why) if why != "'..'" else r"\.\.") as e:
            resolve_in(work, bad, "spec file")
        assert str(e.value).startswith("spec file:")
    assert not (outside / "x.toml").exists()


# -- markdown ------------------------------------------------------------------------
def test_markdown_escape_leaves_no_image_and_no_markup():
    from viser._gui_handles import _parse_markdown

    for name in ["![x](/etc/hosts.png)", "a![b](c.png)", "!", "![", "x)![y](z)", "<img src=x>", "**b** _i_ `c`",
                 "[link](http://e.x)", "\\![x](/a.png)", "line\nbreak"]:
        esc = md_escape(name)
        assert "![" not in esc and "\n" not in esc
        # viser's server-side image rewriting finds nothing to read in the escaped text
        assert _parse_markdown(f"*{esc}* ◀", None) == f"*{esc}* ◀"
        # every punctuation character is escaped, so markdown shows the text as typed
        unescaped = re.sub(r"\\(.)", r"\1", esc)
        assert unescaped == name.replace("\n", " ")


def test_handle_names_are_escaped_in_the_panel_text():
    from meshseq.studio.state import StudioState

    st = StudioState(2, 10)
    st.add_handle([1, 2], name="![x](/etc/passwd.png)")
    md = st.handles_markdown()
    assert "![" not in md and "\\!\\[x\\]" in md


# -- numbers -------------------------------------------------------------------------
@pytest.mark.parametrize("text, value", [("1e-3", 1e-3), ("-5e-3", -5e-3), ("5E-3", 5e-3), (" 0.25 ", 0.25),
                                         ("\u22122", -2.0), ("3", 3.0)])
def test_numbers_accept_scientific_notation(text, value):
    assert parse_number(text, "offset") == value


@pytest.mark.parametrize("text, why", [("1308x", "expected a number"), ("nan", "finite"), ("inf", "finite"),
                                       ("1e308", "expected -10..10"), ("", "expected a number"),
                                       ("1,5", "expected a number")])
def test_numbers_refuse_with_the_field_name(text, why):
    with pytest.raises(UsageError, match=why) as e:
        parse_number(text, "offset", -10, 10)
    assert str(e.value).startswith("offset:")


def test_vectors_and_integers():
    assert parse_vector("0.1, 0 -2e-3", "offset") == [0.1, 0.0, -2e-3]
    with pytest.raises(UsageError, match="3 numbers"):
        parse_vector("1 2", "offset")
    assert parse_number("1e2", "rings", 0, 1000, integer=True) == 100
    with pytest.raises(UsageError, match="whole number"):
        parse_number("2.5", "rings", 0, 1000, integer=True)


# -- the server's checks (real requests) --------------------------------------------------
@pytest.fixture
def studio(tmp_path):
    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    from tabhelpers import fake_tab

    st = Studio(twist_bar(frames=4, cross_divisions=3, length_divisions=4), port=0, workdir=tmp_path).start()
    fake_tab(st)  # studio.view: the widgets of one tab
    yield st
    st.stop()


def _get(url, headers=None):
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=20) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def _ws(studio, path="/", origin=None, host=None, cookie=None):
    """Open a websocket like viser's client; returns ("open", first message) or ("refused", status)."""
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    headers = {}
    if cookie:
        headers["Cookie"] = cookie
    if host:
        headers["Host"] = host
    try:
        with connect(f"ws://127.0.0.1:{studio.port}{path}", origin=origin, additional_headers=headers or None,
                     subprotocols=[f"viser-v{viser.__version__}"], open_timeout=20, max_size=None,
                     proxy=None) as c:
            return "open", c.recv(timeout=20)
    except InvalidStatus as e:
        return "refused", e.response.status_code


def test_page_needs_the_token_and_sets_a_strict_cookie(studio):
    base = f"http://127.0.0.1:{studio.port}/"
    status, _, body = _get(base)
    assert status == 403 and b"<html" not in body.lower() and b"token" in body
    status, _, _ = _get(base + "?token=" + "x" * 32)
    assert status == 403
    status, headers, body = _get(studio.url)
    assert status == 200 and b"<html" in body.lower()
    cookie = headers["Set-Cookie"]
    assert f"meshseq_studio_{studio.port}={studio.token}" in cookie
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    assert headers["Referrer-Policy"] == "no-referrer"
    # the cookie alone opens the page (a reload without the query)
    status, _, _ = _get(base, {"Cookie": f"meshseq_studio_{studio.port}={studio.token}"})
    assert status == 200
    # DNS rebinding: a page of another name that resolves here
    status, _, _ = _get(studio.url, {"Host": f"evil.example:{studio.port}"})
    assert status == 403


def test_websocket_needs_token_origin_and_host(studio):
    port, tok = studio.port, studio.token
    me = f"http://127.0.0.1:{port}"
    cookie = f"meshseq_studio_{port}={tok}"
    # controls: the page's own origin with the cookie, and a script with ?token= and no Origin
    kind, first = _ws(studio, origin=me, cookie=cookie)
    assert kind == "open" and first
    kind, _ = _ws(studio, path=f"/?token={tok}")
    assert kind == "open"
    refused_before = studio.guard.refused
    for kw in [dict(origin=me), dict(),  # no token
               dict(origin="http://evil.example", cookie=cookie),  # another site, even with the token
               dict(origin=f"http://127.0.0.1:{port + 1}", cookie=cookie),  # another port of this machine
               dict(origin=f"https://127.0.0.1:{port}", cookie=cookie),
               dict(path=f"/?token={tok}", origin="null"),
               dict(path="/?token=" + tok[:-1] + ("A" if tok[-1] != "A" else "B"), origin=me),
               dict(origin=f"http://evil.example:{port}", host=f"evil.example:{port}", cookie=cookie)]:
        assert _ws(studio, **kw) == ("refused", 403), kw
    assert studio.guard.refused == refused_before + 8


def test_no_token_only_on_loopback():
    from meshseq.datasets.twist_bar import twist_bar
    from meshseq.studio.app import Studio

    seq = twist_bar(frames=2, cross_divisions=3, length_divisions=3)
    with pytest.raises(UsageError, match="requires the access token"):
        Studio(seq, host="0.0.0.0", port=0, token=False)
    st = Studio(seq, port=0, token=False)
    assert st.token is None and "token" not in st.url
    with pytest.raises(UsageError, match="token"):
        Studio(seq, port=0, token="short")


def test_cli_refuses_no_token_beyond_loopback(capsys):
    from meshseq.cli.app import main

    assert main(["studio", "twist_bar", "--host", "0.0.0.0", "--port", "0", "--no-token"]) == 2
    assert "--no-token" in capsys.readouterr().err


# -- the panel's file actions ----------------------------------------------------------
def test_save_and_export_stay_in_the_work_folder_and_confirm_overwrites(studio, tmp_path):
    s = studio.session
    studio.post("create_handle", vertex=0)
    studio.post("drag", name=None, frame=1, translate=np.array([0.1, 0, 0]), final=True)
    studio.post("propagate")
    assert studio.wait_idle(60) and not studio.errors
    outside = tmp_path.parent / f"{tmp_path.name}_outside.toml"
    outside.write_text("keep = 1\n")
    for p in ["../" + outside.name, str(outside)]:
        studio.post("save_spec", path=p, force=True)
        studio.post("export", path=p.replace(".toml", ".npz"), force=True)
    assert studio.wait_idle(30)
    assert outside.read_text() == "keep = 1\n" and not outside.with_suffix(".npz").exists()
    assert len(studio.errors) == 4 and all("work folder" in e for e in studio.errors), studio.errors
    studio.errors.clear()
    (tmp_path / "edit.toml").write_text("mine = 1\n")
    studio.post("save_spec", path="edit.toml")
    assert studio.wait_idle(30)
    assert (tmp_path / "edit.toml").read_text() == "mine = 1\n"
    assert "Replace existing" in studio.errors[-1] and "--force" not in studio.errors[-1]
    studio.view.g_force.value = True  # the user ticks it
    studio.post("save_spec", path="edit.toml", force=True)
    assert studio.wait_idle(30) and "version" in (tmp_path / "edit.toml").read_text()
    assert studio.view.g_force.value is False  # confirmed once, for that write
    assert s.state.status == "saved spec edit.toml"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]  # no temporaries left


# -- the page script (meshseq.studio.page) ------------------------------------------------
@pytest.mark.parametrize("encoding", ["gzip", None])
def test_the_page_carries_the_studio_script_once_at_the_top_of_its_head(studio, encoding):
    import gzip

    from meshseq.studio.page import PAGE_SCRIPT

    status, headers, body = _get(studio.url, {"Accept-Encoding": encoding} if encoding else {"Accept-Encoding": "identity"})
    assert status == 200 and headers.get("Content-Encoding", "identity") == (encoding or "identity")
    assert int(headers["Content-Length"]) == len(body)  # one Content-Length, the new body's
    html = gzip.decompress(body) if encoding else body
    assert html.count(PAGE_SCRIPT.encode()) == 1
    head = html.lower().index(b"<head")
    # before viser's own scripts: the first <script> of the page is ours
    assert html.index(b"<script") == html.index(PAGE_SCRIPT.encode()) > head
    # and the rest of the page is viser's, byte for byte
    import viser

    from pathlib import Path

    original = (Path(viser.__file__).parent / "client" / "build" / "index.html").read_bytes()
    assert html.replace(PAGE_SCRIPT.encode(), b"") == original


def test_the_page_script_leaves_other_responses_alone():
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    from meshseq.studio.page import with_page_script

    for r in [Response(404, "NOT FOUND", Headers(), b"<head>x"),
              Response(200, "OK", Headers({"Content-Type": "application/javascript"}), b"<head>x")]:
        assert with_page_script(r) is r
