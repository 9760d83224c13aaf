"""A browser tab without a browser: a real :class:`viser.ClientHandle` whose websocket nobody reads.

The studio makes a view per client on ``client.gui`` / ``client.scene``; a fake client lets the
tests drive those views (widget values, gizmo events) and count what each tab holds, without
Chromium.  Its messages go to a buffer of its own; no other client (and no browser) sees them.
"""

from __future__ import annotations

import asyncio
import itertools

_ids = itertools.count(100_000)  # far above viser's own client ids


def fake_client(studio, client_id: int | None = None):
    """A client handle of ``studio.server``, not connected to anything."""
    from viser._viser import ClientHandle
    from viser.infra._async_message_buffer import AsyncMessageBuffer
    from viser.infra._infra import WebsockClientConnection, _ClientHandleState

    server = studio.server
    loop = server._event_loop
    buf = AsyncMessageBuffer(loop, persistent_messages=True)
    cid = next(_ids) if client_id is None else client_id
    conn = WebsockClientConnection(cid, _ClientHandleState(buf, loop))
    return ClientHandle(conn, server)


def fake_tab(studio, client_id: int | None = None):
    """Open a tab for a fake client and return its view (``studio.open_tab``)."""
    return studio.open_tab(fake_client(studio, client_id))


def run_in_loop(studio, coro_fn, *args):
    """Run an async callback (a view's gizmo or widget callback) on the server's event loop."""
    return asyncio.run_coroutine_threadsafe(coro_fn(*args), studio.server._event_loop).result(30)
