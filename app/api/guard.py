"""What every request passes before a router sees it (docs/design.md, *Security and
reliability*).

:class:`Guard` is a plain ASGI middleware (it does not buffer streamed answers):

* **Host check** — the ``Host`` header must be exactly ``host[:port]`` (:func:`parse_host`) and
  name a loopback host (``127.0.0.1``, ``::1``, ``localhost``, ``*.localhost``) or one the user
  allowed (``--allow-host``, ``QLAP_ALLOWED_HOSTS``); anything else is 400, so a DNS-rebinding
  page cannot reach the API.
* **Origin check** — a state-changing request (any method but GET, HEAD, OPTIONS) that carries
  an ``Origin`` must come from the page's own origin (scheme, host and port), and one whose
  ``Sec-Fetch-Site`` says ``cross-site`` or ``same-site`` is refused: 403.
* **JSON only** — a state-changing request with a body must say ``Content-Type:
  application/json`` (a cross-site HTML form cannot): 415.
* **Body limit** — a request body over :data:`BODY_LIMIT` bytes is refused (413) before it is
  parsed, whether it declares its length or is chunked.
* **Token** — with ``--token``/``QLAP_TOKEN`` set, every ``/api`` request needs it, as
  ``Authorization: Bearer TOKEN`` or the ``qlap_token`` cookie that opening ``/?token=TOKEN``
  sets (HttpOnly, SameSite=Strict): 401 otherwise.  The dashboard's own requests carry the
  cookie, so it works unchanged.
"""

from __future__ import annotations

import hmac
import ipaddress
import re
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any
from urllib.parse import parse_qs, urlencode, urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse, RedirectResponse

from app.settings import Settings

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

BODY_LIMIT = 1_000_000
"""Most bytes a request body may have."""
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
TOKEN_COOKIE = "qlap_token"


HOST_NAME = re.compile(r"[a-z0-9_](?:[a-z0-9_-]{0,62})(?:\.[a-z0-9_](?:[a-z0-9_-]{0,62}))*\.?")
"""A host name (or an IPv4 address) as a ``Host`` header may give it: dot-separated labels."""
DEFAULT_PORTS = {"http": 80, "https": 443}


def parse_host(host_header: str) -> tuple[str, int | None] | None:
    """``Host`` header → ``(lower-case name, port or None)``, or ``None`` when it is no
    ``host[:port]`` at all: ``[::1]:80`` → ``("::1", 80)``; ``localhost:80@evil.example``,
    ``a b``, ``::1`` (unbracketed) and ``host:99999`` → ``None``."""
    text = host_header.strip().lower()
    port_text = None
    if text.startswith("["):
        inside, bracket, rest = text[1:].partition("]")
        if not bracket or (rest and not rest.startswith(":")):
            return None
        try:
            name = str(ipaddress.IPv6Address(inside))
        except ValueError:
            return None
        port_text = rest[1:] if rest else None
    else:
        name, colon, port_text = text.partition(":")
        if not colon:
            port_text = None
        if not HOST_NAME.fullmatch(name):
            return None
        name = name.rstrip(".")
    if port_text is None:
        return name, None
    if not (port_text.isascii() and port_text.isdigit() and 0 < int(port_text) < 65536):
        return None
    return name, int(port_text)


def host_name(host_header: str) -> str:
    """``Host`` header → lower-case host without port (``[::1]:80`` → ``::1``); ``""`` when
    the header is no ``host[:port]``."""
    parsed = parse_host(host_header)
    return parsed[0] if parsed is not None else ""


def is_loopback(name: str) -> bool:
    """Whether ``name`` (a host name or address) always means this machine."""
    if name in LOOPBACK_NAMES or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


class Guard:
    """The checks above, in that order, around ``app``."""

    def __init__(self, app: Callable, settings: Settings):
        self.app = app
        self.settings = settings

    def host_allowed(self, name: str) -> bool:
        allowed = self.settings.allowed_hosts
        return bool(name) and (is_loopback(name) or "*" in allowed or name in allowed)

    def token_ok(self, headers: Headers) -> bool:
        token = self.settings.token
        if not token:
            return True
        scheme, _, supplied = headers.get("authorization", "").partition(" ")
        if scheme.lower() == "bearer" and _same(supplied.strip(), token):
            return True
        return _same(_cookie(headers.get("cookie", ""), TOKEN_COOKIE), token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            await refusal(scope, receive, send)
            return
        if scope["method"] not in SAFE_METHODS:
            body = await _bounded_body(headers, receive)
            if body is None:
                await _error(413, f"the request body is larger than {BODY_LIMIT} bytes")(
                    scope, receive, send
                )
                return
            receive = _replay(body, receive)
        await self.app(scope, receive, send)

    def _refusal(self, scope: Scope, headers: Headers) -> Any:
        if not self.host_allowed(host_name(headers.get("host", ""))):
            return _error(
                400,
                "this Host is not allowed; serve with --allow-host NAME "
                "(or QLAP_ALLOWED_HOSTS) to accept it",
            )
        path = scope.get("path", "")
        if path == "/" and self.settings.token:
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            given = query.pop("token", None)
            if given:
                return self._login(given[0], urlencode(query, doseq=True))
        if scope["method"] not in SAFE_METHODS:
            problem = _cross_origin(headers, scope.get("scheme", "http"))
            if problem:
                return _error(403, problem)
            kind = headers.get("content-type")
            if kind is not None and kind.split(";", 1)[0].strip().lower() != "application/json":
                return _error(415, "request bodies must be JSON (Content-Type: application/json)")
        if path.startswith("/api") and not self.token_ok(headers):
            response = _error(
                401,
                "this server needs its token: send 'Authorization: Bearer "
                "TOKEN', or open the dashboard at /?token=TOKEN",
            )
            response.headers["WWW-Authenticate"] = "Bearer"
            return response
        return None

    def _login(self, given: str, rest: str = "") -> Any:
        """The token in the cookie, and on to the page without it (``/?run=5`` kept)."""
        if not _same(given, self.settings.token or ""):
            return _error(401, "wrong token")
        response = RedirectResponse(f"/?{rest}" if rest else "/", status_code=303)
        response.set_cookie(TOKEN_COOKIE, given, httponly=True, samesite="strict", path="/")
        return response


def origin_of(url: str) -> tuple[str, str, int] | None:
    """An ``Origin`` header → ``(scheme, host name, port)`` with the scheme's default port
    filled in; ``None`` for anything that is not exactly ``scheme://host[:port]``."""
    parts = urlsplit(url.strip())
    if parts.scheme not in DEFAULT_PORTS or parts.path or parts.query or parts.fragment:
        return None
    if "@" in parts.netloc or url.strip() != f"{parts.scheme}://{parts.netloc}":
        return None
    host = parse_host(parts.netloc)
    if host is None:
        return None
    return parts.scheme, host[0], host[1] or DEFAULT_PORTS[parts.scheme]


def _cross_origin(headers: Headers, scheme: str) -> str | None:
    """Why a state-changing request is refused as cross-origin, or ``None``: its ``Origin``
    must be this server's own origin, the same scheme, host and port as the request's."""
    origin = headers.get("origin")
    if origin is not None:
        host = parse_host(headers.get("host", ""))
        own = None
        if host is not None and scheme in DEFAULT_PORTS:
            own = (scheme, host[0], host[1] or DEFAULT_PORTS[scheme])
        if own is None or origin_of(origin) != own:
            return (
                "cross-origin request refused: this API only takes state-changing "
                "requests from its own pages"
            )
    elif headers.get("sec-fetch-site", "same-origin") not in ("same-origin", "none"):
        return "cross-site request refused"
    return None


async def _bounded_body(headers: Headers, receive: Receive) -> bytes | None:
    """The whole request body, or ``None`` once it passes :data:`BODY_LIMIT`."""
    length = headers.get("content-length")
    if length is not None and (
        not length.isascii() or not length.isdigit() or int(length) > BODY_LIMIT
    ):
        return None
    chunks: list[bytes] = []
    size = 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            break
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > BODY_LIMIT:
            return None
        chunks.append(chunk)
        if not message.get("more_body", False):
            break
    return b"".join(chunks)


def _replay(body: bytes, receive: Receive) -> Receive:
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()  # http.disconnect, for a streamed answer

    return replay


def _error(code: int, detail: str) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=code)


def _same(given: str, token: str) -> bool:
    return bool(given) and bool(token) and hmac.compare_digest(given.encode(), token.encode())


def _cookie(header: str, name: str) -> str:
    for part in header.split(";"):
        key, _, value = part.strip().partition("=")
        if key == name:
            return value
    return ""
