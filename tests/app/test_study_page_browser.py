"""The study page in a real browser (Debian's Chromium driven by Playwright): a tiny study is
started from the page's form, and its four figures and summary table appear."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT = Path(__file__).resolve().parents[2] / "out" / "tests" / "study_page.png"
FIGURES = ("fig3_reward", "fig4_bang_calls", "fig5_hand_block_calls", "fig6_dbns")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed"),
]


@pytest.fixture
def server(app_settings, serve_app):
    return serve_app(app_settings)


def test_a_study_started_from_the_page_shows_its_figures(server, launch_chromium):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            # wait_for_function compiles its condition with eval, which the page's CSP forbids
            # (the policy itself: tests/app/test_service_headers.py)
            page = browser.new_page(viewport={"width": 1400, "height": 1600}, bypass_csp=True)
            page.goto(f"{server}/static/study.html")
            for field, value in (
                ("name", "page"),
                ("agents", "1"),
                ("steps", "1000"),
                ("evaluate_every", "500"),
                ("episodes", "2"),
            ):
                page.fill(f"#study-form [name={field}]", value)
            # a Ray cluster without its address: the API's reason, on the page
            page.select_option("#study-form [name=backend]", "ray")
            page.click("#study-form button[type=submit]")
            page.wait_for_function(
                "document.getElementById('study-message').textContent.includes('ray_address')",
                timeout=30_000,
            )
            page.select_option("#study-form [name=backend]", "process")
            page.click("#study-form button[type=submit]")
            page.wait_for_function(
                "document.getElementById('study-status').textContent.startsWith('finished')",
                timeout=120_000,
            )
            # one more poll draws the final curves: wait on them, not on time
            figures = " && ".join(
                f"document.querySelectorAll('#{key} .scatterlayer .trace').length >= 2"
                for key in FIGURES
            )
            page.wait_for_function(figures, timeout=120_000)
            page.wait_for_function(
                "document.querySelectorAll('#summary table tr').length === 6", timeout=120_000
            )
            for key in FIGURES:
                traces = page.eval_on_selector_all(f"#{key} .scatterlayer .trace", "t => t.length")
                assert traces >= 2, key  # both conditions
            rows = page.eval_on_selector_all("#summary table tr", "r => r.length")
            assert rows == 3 + 3  # reward table (header + 2 steps) and summary (header + 2)
            # each agent is linked to its run on the dashboard
            with httpx.Client(base_url=server) as api:
                study_id = api.get("/api/studies").json()[0]["id"]
                runs = api.get("/api/runs", params={"study_id": study_id}).json()
            links = page.eval_on_selector_all(
                "#study-agents a", "links => links.map(a => a.getAttribute('href'))"
            )
            assert sorted(links) == sorted(f"/?run={run['id']}" for run in runs)
            assert len(links) == 2  # one agent per condition
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(SCREENSHOT), full_page=True)
        finally:
            browser.close()
