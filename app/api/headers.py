"""Security headers on every answer (docs/design.md, *Security and reliability*).

:class:`SecurityHeaders` is a plain ASGI middleware (streamed answers pass through unbuffered)
that adds, to every HTTP answer, the headers :func:`security_headers` gives for its path:

* ``X-Frame-Options: DENY`` and a Content-Security-Policy with ``frame-ancestors 'none'``: no
  page of another origin (nor of this one) can frame the dashboard, so a click on a framing
  page can never land on its buttons (clickjacking);
* scripts, connections, images and fonts from this origin only (``'self'``); styles also
  inline, because plotly.js writes its own ``<style>`` elements; no plugins, no ``<base>``;
* ``X-Content-Type-Options: nosniff`` and ``Referrer-Policy: no-referrer`` (the dashboard's
  ``/?token=…`` is never sent on to another site).

The policy is chosen per path in :func:`content_security_policy`: FastAPI's ``/docs`` and
``/redoc`` load Swagger UI / ReDoc from a CDN with an inline script, so they get that CDN and
inline scripts, still unframeable.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from app.view.policy import is_view_path, view_policy

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

DOCS_CDN = "https://cdn.jsdelivr.net"
"""Where FastAPI's ``/docs`` and ``/redoc`` pages load their scripts and styles from."""
DOCS_PATHS = ("/docs", "/redoc")

BASE_POLICY: dict[str, str] = {
    "default-src": "'self'",
    "script-src": "'self'",
    "connect-src": "'self'",
    "img-src": "'self' data: blob:",
    "font-src": "'self' data:",
    "style-src": "'self' 'unsafe-inline'",
    "worker-src": "'self'",
    "object-src": "'none'",
    "base-uri": "'none'",
    "form-action": "'self'",
    "frame-ancestors": "'none'",
}
"""The dashboard's and the API's policy."""


def content_security_policy(path: str) -> str:
    """The Content-Security-Policy for an answer to ``path``.

    Every policy keeps ``frame-ancestors 'none'``.  A path that serves another client needs
    its own entry here: the viser 3D client, served under a path of this app, may need e.g.
    ``'wasm-unsafe-eval'`` in ``script-src``, ``blob:`` in ``worker-src`` and its websocket
    (``ws:``/``wss:`` to this host) in ``connect-src`` — give those to its path only.
    """
    policy = dict(BASE_POLICY)
    if is_view_path(path):  # viser's client: see app/view/policy.py for why it needs more
        policy = view_policy(policy)
    if path.startswith(DOCS_PATHS):
        policy["script-src"] = f"'self' 'unsafe-inline' {DOCS_CDN}"
        policy["style-src"] = f"'self' 'unsafe-inline' {DOCS_CDN}"
        policy["img-src"] = "'self' data: https://fastapi.tiangolo.com"
    return "; ".join(f"{name} {value}" for name, value in policy.items())


def security_headers(path: str) -> list[tuple[bytes, bytes]]:
    """The headers every answer to ``path`` carries (raw ASGI pairs)."""
    return [
        (b"x-frame-options", b"SAMEORIGIN" if is_view_path(path) else b"DENY"),
        (b"content-security-policy", content_security_policy(path).encode("latin-1")),
        (b"x-content-type-options", b"nosniff"),
        (b"referrer-policy", b"no-referrer"),
    ]


class SecurityHeaders:
    """Adds :func:`security_headers` to every HTTP answer of ``app`` (replacing any of the
    same name a route set)."""

    def __init__(self, app: Callable):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        extra = security_headers(scope.get("path", ""))
        names = {name for name, _ in extra}

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = [
                    (name, value)
                    for name, value in message.get("headers", [])
                    if name.lower() not in names
                ]
                message = {**message, "headers": headers + extra}
            await send(message)

        await self.app(scope, receive, send_with_headers)
