"""The Content-Security-Policy of viser's client pages (``/viser/…``), and why it differs.

viser's built client is one self-contained page: a single inline script that decompresses the
bundle (WebAssembly, ``DecompressionStream``), runs it from ``blob:`` URLs and renders with
WebGL, in workers made from ``blob:`` URLs.  So, for its path only:

* ``script-src`` allows that one inline script by its SHA-256 (computed from the installed
  client) with ``'strict-dynamic'`` (the loader inserts the unpacked bundle as a script of its
  own, whose hash is not known before it runs), ``'wasm-unsafe-eval'`` (WebAssembly
  compilation), ``'unsafe-eval'`` (the WebAssembly module's JavaScript glue calls
  ``Function(string)``: without it the page throws an uncaught EvalError on load) and ``blob:``;
* ``worker-src`` allows ``blob:`` workers;
* ``connect-src`` allows ``'self'`` (its websocket to this origin, and the ``.viser`` files it
  plays) and ``data:``/``blob:`` (it fetches its own embedded data);
* ``frame-ancestors 'self'``: the dashboard embeds it; no page of another origin can.
"""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import re
from functools import lru_cache
from pathlib import Path

VIEW_PATH = "/viser"


def client_html() -> Path:
    """viser's built client (found without importing viser)."""
    spec = importlib.util.find_spec("viser")
    assert spec is not None and spec.origin is not None, "viser is not installed"
    return Path(spec.origin).resolve().parent / "client" / "build" / "index.html"


@lru_cache(maxsize=1)
def inline_script_hashes() -> tuple[str, ...]:
    """``'sha256-…'`` of each inline script of viser's client page."""
    text = client_html().read_text(encoding="utf-8")
    bodies = re.findall(r"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", text, re.S)
    return tuple(
        "'sha256-" + base64.b64encode(hashlib.sha256(body.encode()).digest()).decode() + "'"
        for body in bodies
    )


def is_view_path(path: str) -> bool:
    return path == VIEW_PATH or path.startswith(VIEW_PATH + "/")


def view_policy(base: dict[str, str]) -> dict[str, str]:
    """``base`` (the app's policy) with what viser's client needs, as above."""
    policy = dict(base)
    policy["script-src"] = " ".join(
        (
            "'self'",
            *inline_script_hashes(),
            "'strict-dynamic'",
            "'wasm-unsafe-eval'",
            "'unsafe-eval'",
            "blob:",
        )
    )
    policy["worker-src"] = "'self' blob:"
    policy["connect-src"] = "'self' data: blob:"
    policy["img-src"] = "'self' data: blob:"
    policy["frame-ancestors"] = "'self'"
    return policy
