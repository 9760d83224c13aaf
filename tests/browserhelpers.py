"""Shared helpers of the studio's browser tests (headless Debian Chromium through playwright): open the studio,
fill / choose / click in its panel until the server has the value, wait on state (never on the clock)."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
#: generous: the test waits on state (the server's values, the page's elements), never on the clock,
#: and a loaded machine (other work on both cores) may take many seconds to render a step
UI_TIMEOUT_MS = 120_000
WAIT_S = 120.0


#: a page script: ``__watch(needle)`` starts recording, with ``performance.now()``, every distinct text the
#: page shows that contains ``needle`` (paragraphs and emphasis: viser's markdown) and every value of a
#: progress bar (``"bar <aria-valuenow>"``), from a MutationObserver; ``__texts`` holds them in order
#: of appearance, ``__unwatch()`` stops.  What the page *showed*, not what the server sent.
TEXT_WATCH = """window.__texts = [];
window.__watch = function (needle) {
  window.__texts = [];
  const seen = () => {
    for (const el of document.querySelectorAll('p, em, [role=progressbar]')) {
      const t = el.getAttribute('role') === 'progressbar'
        ? 'bar ' + (el.getAttribute('aria-valuenow') || el.style.width) : el.textContent;
      if (t && (t.includes(needle) || t.startsWith('bar ')) && !window.__texts.some((x) => x[1] === t))
        window.__texts.push([performance.now(), t]);
    }
  };
  const obs = new MutationObserver(seen);
  obs.observe(document.body, {subtree: true, childList: true, characterData: true, attributes: true,
                              attributeFilter: ['aria-valuenow', 'style']});
  window.__unwatch = () => obs.disconnect();
  seen();
};"""


def chromium_path() -> str:
    """The Debian Chromium (skips the test without it or without playwright)."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"Chromium not found at {CHROMIUM} (make test installs it via scripts/install-system-deps.sh)")
    pytest.importorskip("playwright.sync_api", reason="playwright (the test extra) is not installed")
    return CHROMIUM


def open_studio(pw, studio, profile, width: int = 1280, height: int = 800):
    """A fresh Chromium profile on the studio's URL, once its panel is up and the page connected:
    ``(context, page)``; the caller closes the context."""
    ctx = pw.chromium.launch_persistent_context(
        str(profile), executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS,
        viewport={"width": width, "height": height})
    try:
        page = ctx.pages[0] if ctx.pages else ctx.new_page()
        page.set_default_timeout(UI_TIMEOUT_MS)  # every playwright step: actionability waits, generous
        n = len(studio.server.get_clients())
        page.goto(studio.url)
        page.get_by_role("button", name="Create handle", exact=True).wait_for(timeout=UI_TIMEOUT_MS)
        wait_for(lambda: len(studio.server.get_clients()) > n, what="the browser to connect")
    except BaseException:
        ctx.close()
        raise
    return ctx, page


def open_tab(ctx, studio):
    """Another tab of the browser ``ctx`` on the studio's URL: ``(page, view)``, once its panel is up;
    ``view`` is the studio's view of that tab (:class:`meshseq.studio.view.StudioView`)."""
    before = set(studio.server.get_clients())
    page = ctx.new_page()
    page.set_default_timeout(UI_TIMEOUT_MS)
    page.goto(studio.url)
    page.get_by_role("button", name="Create handle", exact=True).wait_for(timeout=UI_TIMEOUT_MS)
    wait_for(lambda: set(studio.server.get_clients()) - before, what="the tab to connect")
    (cid,) = set(studio.server.get_clients()) - before
    wait_for(lambda: cid in studio.views, what="the tab's view")
    return page, studio.views[cid]


def view_of(studio, before: set):
    """The studio's view of the one client that connected since ``before`` (a set of client ids)."""
    wait_for(lambda: len(set(studio.server.get_clients()) - before) == 1, what="one new tab")
    (cid,) = set(studio.server.get_clients()) - before
    wait_for(lambda: cid in studio.views, what="the tab's view")
    return studio.views[cid]


def row_inputs(page, label: str):
    """The <input>s of the panel row whose label text is exactly ``label``."""
    lab = page.locator("p", has_text=re.compile(rf"^{re.escape(label)}$")).first
    row = lab.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")
    return row.locator("input:not([type=hidden])")


def set_input(page, label: str, value, done, index: int = 0) -> None:
    """Type a number into (component ``index`` of) a panel input and press Enter, until ``done()``
    (the server has it)."""
    def step():
        box = row_inputs(page, label).nth(index)
        box.click(timeout=15_000)
        box.fill(str(value), timeout=15_000)
        box.press("Enter", timeout=15_000)

    retry(step, done, what=f"{label!r}[{index}] = {value} on the server")


def fill_text(page, label: str, value: str, handle) -> None:
    """Type into a text field (it sends on change: Tab out), until the server has the value."""
    def step():
        box = row_inputs(page, label).first
        box.fill(value, timeout=15_000)
        box.press("Tab", timeout=15_000)

    retry(step, lambda: handle.value == value, what=f"{label!r} = {value!r} on the server")


def retry(step, done, what: str, timeout: float = WAIT_S, attempt_s: float = 15.0) -> None:
    """Do ``step()`` until ``done()``: a click lost in a re-render of the panel (a loaded machine)
    is made again.  ``step`` may raise playwright's errors (an element that left the page)."""
    t_end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > t_end:
            wait_for(done, timeout=0, what=what)  # raises with the studio's status
        try:
            step()
        except Exception:  # noqa: BLE001 -- playwright's timeout / detached element: try again
            pass
        t0 = time.monotonic()
        while not done() and time.monotonic() - t0 < attempt_s:
            time.sleep(0.05)


def choose(page, label: str, option: str, done) -> None:
    """Pick ``option`` in the dropdown ``label``, until the server has it (``done()``)."""
    def step():
        opt = page.get_by_role("option", name=option, exact=True)
        if not opt.is_visible():
            page.get_by_label(label, exact=True).click(timeout=15_000)
        opt.click(timeout=15_000)

    retry(step, done, what=f"{label!r} = {option!r} on the server")


def click_button(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


#: the studio under test, for failure messages
CURRENT: dict = {}


def wait_for(cond, timeout: float = WAIT_S, what: str = "condition") -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            st = CURRENT.get("studio")
            extra = f" (status: {st.session.state.status!r}; errors: {st.errors})" if st is not None else ""
            raise AssertionError(f"timed out waiting for {what}{extra}")
        time.sleep(0.05)
