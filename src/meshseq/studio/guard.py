"""Access control for the studio's server: a token, and Host and Origin checks.

viser serves its page and its websocket from one ``websockets`` server and offers no hook
to refuse a client.  :func:`guarded` wraps that server's opening-handshake hook (the
``process_request`` it passes to ``websockets.asyncio.server.serve``) for the viser server
created inside the ``with`` block, so every HTTP request and every websocket handshake
goes through :meth:`Guard.check` first:

- **Host** must name this machine's loopback interface (``127.0.0.1``, ``localhost``,
  ``[::1]``) with the served port when the studio binds a loopback address, which stops
  DNS-rebinding pages; on another interface any host name is accepted (the token is then
  mandatory).
- **Origin**, when the client sends one (browsers always do on a websocket), must be the
  page's own origin ``http://<Host>``: a page from another site, or another port of this
  machine, is refused.
- **Token**: an unguessable string (``secrets.token_urlsafe``) in the URL the CLI prints
  (``?token=…``, as Jupyter does).  The page request that carries it sets an HttpOnly,
  SameSite=Strict cookie named after the port, which the page's websocket handshake then
  sends; a script or a second client may send ``?token=`` on the websocket URL instead.

A refused request gets ``403`` and a one-line text body; nothing of the scene is sent. A page
let through gets the studio's page script (:mod:`.page`) and headers that keep its URL (the
token) out of referrers and frames.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import inspect
import secrets
import threading
import types
from urllib.parse import parse_qs, urlsplit

from .page import with_page_script

__all__ = ["LOOPBACK_HOSTS", "Guard", "guarded", "is_loopback", "new_token"]

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")

_create = threading.Lock()  # one guarded viser server is created at a time
_lock = threading.Lock()  # guards _pending
_pending: list = []  # the guard for the server being created (read by the serve wrapper)


def new_token() -> str:
    """An unguessable access token (32 URL-safe characters, 192 bits)."""
    return secrets.token_urlsafe(24)


def is_loopback(host: str) -> bool:
    """True for an address or name that reaches only this machine."""
    if host in LOOPBACK_HOSTS:
        return True
    import ipaddress

    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _split_host(value: str) -> tuple[str, int | None] | None:
    """``"127.0.0.1:8080"`` -> ``("127.0.0.1", 8080)``, ``"[::1]:80"`` -> ``("::1", 80)``,
    ``"example"`` -> ``("example", None)``; None for a malformed value."""
    value = value.strip().lower()
    if value.startswith("["):
        host, sep, rest = value[1:].partition("]")
        if not sep:
            return None
    else:
        host, sep, rest = value.partition(":")
        rest = sep + rest
    if not rest:
        return host, None
    if rest.startswith(":") and rest[1:].isdigit():
        return host, int(rest[1:])
    return None


class Guard:
    """Decides, per HTTP request or websocket handshake, whether it may reach viser.

    Parameters
    ----------
    token : str or None
        The access token; ``None`` switches the token off (loopback only, see :class:`Studio`).
    bind_host : str
        The address the server binds.
    """

    def __init__(self, token: str | None, bind_host: str):
        self.token = token
        self.bind_host = bind_host
        self.loopback = is_loopback(bind_host)
        self.refused = 0  # requests refused, for tests and the log

    def cookie_name(self, port: int) -> str:
        return f"meshseq_studio_{port}"

    def _token_ok(self, request, port: int) -> tuple[bool, bool]:
        """(token accepted, token came in the query)."""
        if self.token is None:
            return True, False
        query = parse_qs(urlsplit(request.path).query)
        for t in query.get("token", []):
            if hmac.compare_digest(t.encode(), self.token.encode()):
                return True, True
        name = self.cookie_name(port)
        for header in request.headers.get_all("Cookie"):
            for part in header.split(";"):
                k, _, v = part.strip().partition("=")
                if k == name and hmac.compare_digest(v.encode(), self.token.encode()):
                    return True, False
        return False, False

    def check(self, connection, request) -> tuple[str | None, bool]:
        """``(reason it is refused or None, set the cookie)`` for one request."""
        port = int(connection.local_address[1])
        hosts = request.headers.get_all("Host")
        if len(hosts) != 1:
            return "expected one Host header", False
        split = _split_host(hosts[0])
        if split is None or (split[1] or 80) != port:
            return f"unexpected Host header {hosts[0]!r}", False
        host, hport = split
        if self.loopback and host not in LOOPBACK_HOSTS:
            return f"unexpected Host header {hosts[0]!r} (the studio serves this machine only)", False
        origins = request.headers.get_all("Origin")
        if len(origins) > 1:
            return "expected at most one Origin header", False
        if origins:
            o = urlsplit(origins[0].strip().lower())
            ohost, oport = o.hostname or "", o.port or 80
            if o.scheme != "http" or ohost != host or oport != (hport or 80):
                return f"cross-origin request from {origins[0]!r} refused", False
        ok, in_query = self._token_ok(request, port)
        if not ok:
            return "missing or wrong access token: open the URL that `meshseq studio` printed", False
        return None, in_query

    def wrap(self, inner):
        """A ``process_request`` that checks first, then hands allowed requests to ``inner``."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        guard = self

        async def process_request(connection, request):
            reason, set_cookie = guard.check(connection, request)
            if reason is not None:
                guard.refused += 1
                body = f"meshseq studio: {reason}\n".encode()
                return Response(http.HTTPStatus.FORBIDDEN, "Forbidden",
                                Headers({"Content-Type": "text/plain; charset=utf-8",
                                         "Content-Length": str(len(body)), "Cache-Control": "no-store"}), body)
            response = inner(connection, request) if inner is not None else None
            if inspect.isawaitable(response):
                response = await response
            if response is not None:  # the page (a websocket handshake gets None: go on)
                response = with_page_script(response)
                h = response.headers
                h["Cache-Control"] = "no-store"
                h["Referrer-Policy"] = "no-referrer"  # the token is in the page's URL
                h["X-Frame-Options"] = "DENY"
                h["Content-Security-Policy"] = "frame-ancestors 'none'"
                if set_cookie and guard.token is not None:
                    port = int(connection.local_address[1])
                    h["Set-Cookie"] = (f"{guard.cookie_name(port)}={guard.token}; Path=/; HttpOnly; "
                                       "SameSite=Strict")
            return response

        return process_request


class _Namespace(types.SimpleNamespace):
    """A module stand-in: the given attributes, everything else from ``base``."""

    def __init__(self, base, **kw):
        super().__init__(**kw)
        object.__setattr__(self, "_base", base)

    def __getattr__(self, name):
        return getattr(object.__getattribute__(self, "_base"), name)


def _install() -> None:
    """Route viser's calls of ``websockets.asyncio.server.serve`` through :func:`_serve` (once).

    Only viser's own module sees the replacement (its global ``websockets`` becomes a
    stand-in that differs in that one function); other users of ``websockets`` are untouched.
    """
    import websockets
    import websockets.asyncio.server
    from viser.infra import _infra

    if isinstance(_infra.websockets, _Namespace):
        return
    real_serve = websockets.asyncio.server.serve

    def _serve(handler, host=None, port=None, **kw):
        with _lock:
            guard = _pending[-1] if _pending else None
        if guard is not None:
            kw["process_request"] = guard.wrap(kw.get("process_request"))
        return real_serve(handler, host, port, **kw)

    server_ns = _Namespace(websockets.asyncio.server, serve=_serve)
    _infra.websockets = _Namespace(websockets, asyncio=_Namespace(websockets.asyncio, server=server_ns))


@contextlib.contextmanager
def guarded(guard: Guard):
    """Every viser server created inside the block checks requests with ``guard``."""
    with _create:
        _install()
        with _lock:
            _pending.append(guard)
        try:
            yield guard
        finally:
            with _lock:
                _pending.remove(guard)
