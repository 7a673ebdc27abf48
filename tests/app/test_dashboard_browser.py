"""The dashboard in a real browser (Debian's Chromium driven by Playwright; no download).

The page loads, a run is started from its form, a chart gains points, the viser iframe
connects, and a screenshot is saved under ``out/tests/`` (git-ignored) for a person to look at.
"""

from __future__ import annotations

import time
from pathlib import Path
from urllib.parse import urlsplit

import pytest

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT_DIR = Path(__file__).resolve().parents[2] / "out" / "tests"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed"),
]


def _network_host(url: str) -> str | None:
    """The host a request went to over the network; None for data:, blob: and the like."""
    parts = urlsplit(url)
    return parts.hostname if parts.scheme in ("http", "https", "ws", "wss") else None


@pytest.fixture
def server(app_settings, serve_app):
    import dataclasses

    return serve_app(dataclasses.replace(app_settings, view=True, view_fps=10))


def test_dashboard_starts_a_run_and_shows_it_live(server, launch_chromium):
    from playwright.sync_api import sync_playwright

    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1700})
            errors: list[str] = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            hosts: set[str] = set()
            page.context.on("request", lambda request: hosts.add(_network_host(request.url)))
            page.goto(server + "/")
            assert page.title() == "QLAP — a developing agent, live"
            page.wait_for_function("typeof Plotly !== 'undefined'")
            page.wait_for_selector("#hidden-vars input[value='bang']")

            page.fill("input[name=name]", "from the browser")
            page.fill("input[name=steps]", "10000000")
            page.fill("input[name=evaluate_every]", "")
            page.click("#start-button")
            page.wait_for_selector("#form-message.ok", timeout=10_000)
            assert page.inner_text("#form-message") == "started run 1"
            page.wait_for_selector("#runs tbody tr.selected", timeout=10_000)

            page.wait_for_function(
                "document.getElementById('chart-dbns').data?.[0]?.x?.length >= 3", timeout=60_000
            )
            page.wait_for_function(
                "document.getElementById('chart-block').data?.[0]?.x?.length >= 3", timeout=30_000
            )
            moved = page.evaluate("document.getElementById('chart-block').data[0].y")
            assert moved == sorted(moved) and moved[0] >= 0  # a count over the world's life
            page.wait_for_function(
                "document.getElementById('viser').src.startsWith('http://localhost:')",
                timeout=60_000,
            )
            viser = page.frame_locator("#viser")
            viser.locator("canvas").first.wait_for(timeout=60_000)
            viser.get_by_text("Connected").first.wait_for(timeout=60_000)

            status = page.inner_text("#selected-status")
            assert "updated" in status
            # Once the 3D view has loaded (its page shares the renderer's thread), the page
            # refreshes at least once a second.
            page.wait_for_function("Number(document.body.dataset.refreshMs) < 1000", timeout=15_000)
            refreshes = int(page.evaluate("document.body.dataset.refreshes"))
            time.sleep(3.0)
            gained = int(page.evaluate("document.body.dataset.refreshes")) - refreshes
            assert gained >= 3, f"{gained} refreshes in 3 s"
            points = page.evaluate("document.getElementById('chart-dbns').data[0].x.length")
            page.wait_for_function(  # the agent pauses to learn every 2000 steps: allow that
                f"document.getElementById('chart-dbns').data[0].x.length > {points}", timeout=15_000
            )
            page.evaluate("Plotly.relayout('chart-dbns', {'xaxis.range': [0, 1234]})")
            time.sleep(2.1)  # two polls, each redrawing every chart
            zoom = page.evaluate("document.getElementById('chart-dbns').layout.xaxis.range")
            assert zoom == [0, 1234], "a redraw lost the user's zoom"
            page.evaluate("Plotly.relayout('chart-dbns', {'xaxis.autorange': true})")
            # the reward chart's hover says whether the skill itself ran (paired evaluation)
            note = page.evaluate(
                "evaluationNote({called_episodes: 3, episodes: 100, "
                "paired_difference: 0.5, paired_stderr: 0.25})"
            )
            assert note == (
                "qa(bang, 1) called in 3 of 100 episodes; own − random by episode 0.50 ± 0.25"
            )
            assert page.evaluate("evaluationNote({episodes: 100})") == ""
            page.screenshot(path=str(SCREENSHOT_DIR / "dashboard.png"), full_page=True)

            page.click("#runs tbody tr.selected button[data-action=stop]")
            page.wait_for_function(
                "document.querySelector('#runs tbody tr.selected td:nth-child(3)')"
                ".textContent === 'stopped'",
                timeout=15_000,
            )
            # why no model: the pairs of the run's final checkpoint, read back in a table
            page.fill("#pairs-consequent", "h_x'->+")
            page.fill("#pairs-min", "5")
            page.click("#pairs-button")
            page.wait_for_selector("#pairs-table tbody tr", timeout=30_000)
            rows = page.locator("#pairs-table tbody tr").all_inner_texts()
            assert any(
                r.startswith("u_x→(0, +∞) ⇒ h_x'→+") and "the DBN exists: DBN#" in r for r in rows
            ), rows
            assert "pairs in the checkpoint at step" in page.text_content("#pairs-message")
            page.locator("#pairs-panel").screenshot(path=str(SCREENSHOT_DIR / "pairs.png"))
            page.fill("#pairs-consequent", "bang->2")
            page.click("#pairs-button")
            page.wait_for_function(
                "document.querySelector('#pairs-message').textContent"
                ".startsWith('422: the agent at step')",
                timeout=15_000,
            )
            assert page.locator("#pairs-table tbody tr").count() == 0
            # the chain to qa(bang, 1), link by link, from the same checkpoint
            page.click("#ladder-button")
            page.wait_for_selector("#ladder-table tbody tr", timeout=30_000)
            links = page.locator("#ladder-table tbody tr").all_inner_texts()
            assert len(links) == 11, links
            assert links[0].startswith("motor ⇒ hand (u_x ⇒ h_x'→+)"), links
            assert "x_rl at 0; x_lr at 0; y_tb at 0 and 1.8" in links[2], links
            assert "first broken link: " in page.text_content("#ladder-message")
            page.locator("#pairs-panel").screenshot(path=str(SCREENSHOT_DIR / "ladder.png"))
            assert errors == []
            assert hosts <= {"127.0.0.1", "localhost", None}, f"the page fetched from {hosts}"
        finally:
            browser.close()
