"""No other site can frame the dashboard (app/api/headers.py; docs/design.md, *Security and
reliability*): every answer says ``X-Frame-Options: DENY`` and a Content-Security-Policy with
``frame-ancestors 'none'``, and in a real browser a page on another origin that frames the
dashboard (iframe, object, embed, a sandboxed or nested frame, the 3D view's page) gets nothing
of it.
"""

from __future__ import annotations

import http.server
import socket
import threading
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
DASHBOARD_POLICY = (
    "default-src 'self'; script-src 'self'; connect-src 'self'; img-src 'self' data: blob:; "
    "font-src 'self' data:; style-src 'self' 'unsafe-inline'; worker-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("GET", "/", 200),
        ("GET", "/static/study.html", 200),
        ("GET", "/static/dashboard.js", 200),
        ("GET", "/api/runs", 200),
        ("GET", "/api/runs/7", 404),
        ("POST", "/api/runs/7/stop", 404),
        ("GET", "/openapi.json", 200),
        ("GET", "/nowhere", 404),
    ],
)
def test_every_answer_forbids_framing(client, method, path, status):
    response = client.request(method, path)
    assert response.status_code == status
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["content-security-policy"] == DASHBOARD_POLICY
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["referrer-policy"] == "no-referrer"


def test_the_guards_refusals_forbid_framing_too(client):
    refused = client.get("/", headers={"Host": "evil.example"})
    assert refused.status_code == 400
    assert refused.headers["x-frame-options"] == "DENY"
    assert "frame-ancestors 'none'" in refused.headers["content-security-policy"]


def test_a_500_forbids_framing_too(app_settings, monkeypatch):
    from fastapi.testclient import TestClient

    from app import db
    from app.main import create_app

    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(db, "list_runs", broken)
    with TestClient(create_app(app_settings), raise_server_exceptions=False) as client:
        response = client.get("/api/runs")
    assert response.status_code == 500
    assert response.headers["x-frame-options"] == "DENY"
    assert response.headers["content-security-policy"] == DASHBOARD_POLICY


def test_the_api_docs_page_may_load_its_cdn_but_not_be_framed(client):
    response = client.get("/docs")
    assert response.status_code == 200
    policy = response.headers["content-security-policy"]
    assert "script-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net" in policy
    assert policy.endswith("frame-ancestors 'none'")
    assert response.headers["x-frame-options"] == "DENY"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def foreign_site(tmp_path):
    """``foreign_site(html) -> URL``: a page served from another origin (``localhost`` on a
    port of its own; the dashboard is at ``127.0.0.1``)."""
    servers = []

    def serve(html: str) -> str:
        (tmp_path / "frame.html").write_text(html, encoding="utf-8")

        class Handler(http.server.SimpleHTTPRequestHandler):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, directory=str(tmp_path), **kwargs)

            def log_message(self, *args):
                pass

        port = _free_port()
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return f"http://localhost:{port}/frame.html"

    yield serve
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed")
def test_a_page_on_another_origin_that_frames_the_dashboard_gets_nothing(
    app_settings, serve_app, foreign_site, launch_chromium, wait_for
):
    from playwright.sync_api import sync_playwright

    dashboard = serve_app(app_settings)
    framing = foreign_site(
        f"""<!doctype html><title>a foreign site</title>
        <iframe id="plain" src="{dashboard}/" width="800" height="600"></iframe>
        <iframe id="sandboxed" sandbox="allow-scripts allow-forms allow-same-origin"
                src="{dashboard}/?run=1"></iframe>
        <iframe id="study" src="{dashboard}/static/study.html"></iframe>
        <iframe id="viser" src="{dashboard}/viser/"></iframe>
        <iframe id="nested" srcdoc='<iframe src="{dashboard}/"></iframe>'></iframe>
        <object id="object" data="{dashboard}/" type="text/html"></object>
        <embed id="embed" src="{dashboard}/" type="text/html">
        <p id="loaded">loaded</p>"""
    )
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(bypass_csp=False)
            blocked = []
            page.on(
                "console",
                lambda m: blocked.append(m.text) if "frame-ancestors" in m.text else None,
            )
            page.goto(framing)
            page.wait_for_selector("#loaded")
            # every one of the seven embeddings is tried, and refused, by the browser (the
            # 3D view's client may be framed by the dashboard's own origin only)
            wait_for(lambda: len(blocked) >= 7, timeout=60)
            assert all(
                "frame-ancestors 'none'" in text or "frame-ancestors 'self'" in text
                for text in blocked
            )
            framed = [f for f in page.frames if f is not page.main_frame]
            refused = [f for f in framed if f.url != "about:srcdoc"]
            # iframes (plain, sandboxed, the study page, the 3D view, nested) and the object
            assert len(refused) >= 6
            assert {f.url for f in refused} == {"chrome-error://chromewebdata/"}
            for frame in refused:
                assert frame.evaluate("document.getElementById('runs')") is None
                assert frame.evaluate("document.getElementById('start-form')") is None
            assert page.evaluate("document.title") == "a foreign site"
            # the dashboard itself, opened directly, loads under its own policy
            for path in ("/", "/static/study.html"):
                own = browser.new_page(bypass_csp=False)
                violations = []
                own.on(
                    "console",
                    lambda m, seen=violations: (
                        seen.append(m.text) if "Content Security" in m.text else None
                    ),
                )
                own.goto(f"{dashboard}{path}")
                own.wait_for_load_state("load")
                wait_for(lambda own=own: own.evaluate("typeof Plotly !== 'undefined'"))
                assert own.evaluate("document.querySelectorAll('script[src]').length") >= 2
                assert violations == []
        finally:
            browser.close()
