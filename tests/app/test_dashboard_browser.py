"""The dashboard in a real browser (Debian's Chromium driven by Playwright; no download).

Two finished runs: the 3D view (viser's client in a frame, tests/app/test_view_browser.py
drives it) follows the selection; the action view, the DBN table and the glossary; the
selection and compare set survive a reload; delete asks first; every request and websocket
goes to the one origin.  A live run started from the form (transfer, parameters, pace) is
followed live, re-paced and stopped.  Every wait
is on a condition, never on time.  Screenshots go to ``out/tests/`` (git-ignored).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT_DIR = Path(__file__).resolve().parents[2] / "out" / "tests"
LONG = 120_000  # ms: generous, for a loaded machine; every wait ends as soon as its condition holds

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed"),
]


@pytest.fixture
def server(app_settings, serve_app):
    return serve_app(app_settings)


def finished_runs(server: str, wait_for, *steps: int) -> list[int]:
    ids = []
    with httpx.Client(base_url=server) as api:
        for count in steps:
            answer = api.post(
                "/api/runs", json={"steps": count, "evaluate_every": None, "name": f"{count}"}
            )
            assert answer.status_code == 201, answer.text
            ids.append(answer.json()["id"])
        for run_id in ids:
            wait_for(
                lambda run_id=run_id: api.get(f"/api/runs/{run_id}").json()["status"] == "finished",
                timeout=240,
            )
    return ids


def watch_page(browser, server):
    """A page, with what it asked for and any error it met."""
    # Playwright's wait_for_function compiles its condition with eval, which the page's
    # Content-Security-Policy forbids: bypassed here only (tests/app/test_service_headers.py
    # checks the policy; tests/app/test_view_browser.py runs under it)
    page = browser.new_page(viewport={"width": 1400, "height": 900}, bypass_csp=True)
    seen = {"requests": [], "websockets": [], "errors": [], "failed": []}
    page.on("request", lambda request: seen["requests"].append(request.url))
    page.on("websocket", lambda socket: seen["websockets"].append(socket.url))
    page.on("pageerror", lambda error: seen["errors"].append(str(error)))
    page.on(
        "response",
        lambda r: (
            seen["failed"].append(f"{r.status} {urlsplit(r.url).path}") if r.status >= 400 else None
        ),
    )
    return page, seen


def address_is(query: str) -> str:
    """A condition: the page's address is ``?query``, leaving out the view's step (the address
    follows the step the view shows)."""
    return (
        "location.search.slice(1).split('&').filter((p) => !p.startsWith('step='))"
        f".join('&') === '{query}'"
    )


def view_step(view) -> int | None:
    """The step viser's panel shows (in the dashboard's frame ``view``)."""
    found = re.search(r"^step ([\d,]+)$", view.locator("body").inner_text(), re.M)
    return int(found.group(1).replace(",", "")) if found else None


def _smoothed(values: list[float], weight: float) -> list[float]:
    """TensorBoard's smoothing: an exponential moving average, debiased at the start."""
    out, last = [], 0.0
    for count, value in enumerate(values, start=1):
        last = last * weight + (1 - weight) * value
        out.append(last / (1 - weight**count))
    return out


def test_view_structure_reload_and_delete_on_finished_runs(server, launch_chromium, wait_for):
    from playwright.sync_api import sync_playwright

    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    first, second = finished_runs(server, wait_for, 6000, 600)
    with httpx.Client(base_url=server) as api:
        dbns = api.get(f"/api/runs/{first}/dbns").json()["dbns"]
        metrics = api.get(f"/api/runs/{first}/metrics", params={"fields": "step,dbns"}).json()
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page, seen = watch_page(browser, server)
            # the newest run is shown first; the 3D view is viser's client for the selected run,
            # connected before another run is chosen (else its socket may never open)
            with page.expect_websocket(
                lambda socket: urlsplit(socket.url).path == f"/viser/{second}", timeout=LONG
            ):
                page.goto(server + "/")
            assert page.title() == "QLAP — a developing agent, live"
            page.wait_for_function(
                f"document.getElementById('view-frame').getAttribute('src') === '/viser/{second}/'",
                timeout=LONG,
            )
            page.click(f"#runs tbody tr[data-run-id='{first}'] td:nth-child(2)")
            page.wait_for_function(
                address_is(f"run={first}"),
                timeout=LONG,
            )
            page.wait_for_function(
                f"document.getElementById('view-frame').getAttribute('src') === '/viser/{first}/'",
                timeout=LONG,
            )
            assert page.get_attribute("#view-export", "href") == f"/api/runs/{first}/export.viser"
            page.frame_locator("#view-frame").locator("canvas").first.wait_for(timeout=LONG)
            # the step the paused view shows is in the address (a reload opens it there)
            page.wait_for_function("location.search.includes('step=6000')", timeout=LONG)
            page.screenshot(path=str(SCREENSHOT_DIR / "dashboard.png"))
            # viser's client draws its canvas every frame; with this machine's software WebGL
            # that starves the page (a click waits for two stable frames): hidden from here on,
            # where the rest of the page is under test (viser stops drawing out of view)
            page.eval_on_selector("#view-frame", "(el) => { el.style.display = 'none'; }")

            # the action view: the hand's first skill, its plan from a DBN on the motor
            action = page.locator('#action-tree details[data-action="qa(h_x\', (0, +∞))"]')
            action.wait_for(timeout=LONG)
            action.locator("summary").first.click()
            plan = action.locator("li.plan").first
            assert "u_x→(0, +∞) ⇒ h_x'→+" in plan.inner_text()
            assert "subaction qa(u_x, (0, +∞)) (a motor command)" in plan.inner_text()
            page.wait_for_function(
                f"document.querySelectorAll('#dbn-table tbody tr').length === {len(dbns)}",
                timeout=LONG,
            )
            page.fill("#dbns-filter", "plan")
            shown = page.locator("#dbn-table tbody tr").count()
            assert shown == sum(1 for d in dbns if d["plan"])
            glossary = page.locator("#landmark-table tbody tr[data-variable=x_rl]").inner_text()
            assert "the hand's right side minus the block's left side" in glossary
            page.locator("#structure-panel").screenshot(path=str(SCREENSHOT_DIR / "actions.png"))

            # the selection and the compare set are in the address: a reload keeps them
            page.click(f"#runs tbody tr[data-run-id='{second}'] input[type=checkbox]")
            page.wait_for_function(
                address_is(f"run={first}&compare={second}"),
                timeout=LONG,
            )
            page.reload()
            page.wait_for_selector(f"#runs tbody tr.selected[data-run-id='{first}']", timeout=LONG)
            assert page.is_checked(f"#runs tbody tr[data-run-id='{second}'] input[type=checkbox]")
            page.wait_for_function(
                "document.getElementById('chart-dbns').data?.length === 2", timeout=LONG
            )
            # smoothing (TensorBoard's debiased moving average) and log scale, on every chart
            raw = [row["dbns"] for row in metrics]
            page.eval_on_selector(
                "#smoothing", "(el) => { el.value = '0.5'; el.dispatchEvent(new Event('input')); }"
            )
            page.wait_for_function(
                f"JSON.stringify(document.getElementById('chart-dbns').data[0].y) !== "
                f"'{json.dumps(raw, separators=(',', ':'))}'",
                timeout=LONG,
            )
            smoothed = page.evaluate("document.getElementById('chart-dbns').data[0].y")
            assert smoothed[0] == raw[0] and smoothed[-1] == pytest.approx(_smoothed(raw, 0.5)[-1])
            page.check("#log-scale")
            page.wait_for_function(
                address_is(f"run={first}&compare={second}&smooth=0.5&log=1"),
                timeout=LONG,
            )  # smoothing and log scale are in the address too
            for chart in ("chart-dbns", "chart-speed", "chart-actions"):
                page.wait_for_function(
                    f"document.getElementById('{chart}').layout.yaxis.type === 'log'",
                    timeout=LONG,
                )
            assert page.evaluate("document.getElementById('chart-reward').layout.yaxis.type") != (
                "log"
            )  # rewards go below zero
            page.uncheck("#log-scale")
            page.hover("#chart-dbns")
            assert page.locator("[data-title*='Chart Studio'], [data-title*='Cloud']").count() == 0

            # the run table sorts by a heading and filters on any column
            rows = "[...document.querySelectorAll('#runs tbody tr.run')].map(r => r.dataset.runId)"
            assert page.evaluate(rows) == [str(second), str(first)]  # newest first
            page.click("#runs th[data-sort=step]")
            assert page.evaluate(rows) == [str(second), str(first)]  # 600 steps, then 6000
            page.click("#runs th[data-sort=step]")
            assert page.evaluate(rows) == [str(first), str(second)]
            page.fill("#runs-filter", "6000")
            assert page.evaluate(rows) == [str(first)]
            page.fill("#runs-filter", "")

            # delete asks first: dismissed, the run stays; accepted, it goes
            asked: list[str] = []

            def answer(dialog, accept):
                asked.append(dialog.message)
                dialog.accept() if accept else dialog.dismiss()

            page.once("dialog", lambda dialog: answer(dialog, False))
            page.click(f"#runs tbody tr[data-run-id='{second}'] button[data-action=delete]")
            assert asked == [
                f"Delete run #{second} 600 (600 steps)? Its log and checkpoints are removed for "
                "good."
            ]
            with httpx.Client(base_url=server) as api:
                assert api.get(f"/api/runs/{second}").status_code == 200
            page.once("dialog", lambda dialog: answer(dialog, True))
            page.click(f"#runs tbody tr[data-run-id='{second}'] button[data-action=delete]")
            page.wait_for_selector(f"#runs tbody tr[data-run-id='{second}']", state="detached")
            with httpx.Client(base_url=server) as api:
                assert api.get(f"/api/runs/{second}").status_code == 404
            page.wait_for_function(
                address_is(f"run={first}&smooth=0.5"),
                timeout=LONG,
            )

            # why no model, and the chain to qa(bang, 1), from the final checkpoint
            page.fill("#pairs-consequent", "h_x'->+")
            page.fill("#pairs-min", "5")
            page.click("#pairs-button")
            page.wait_for_selector("#pairs-table tbody tr", timeout=LONG)
            rows = page.locator("#pairs-table tbody tr").all_inner_texts()
            assert any(
                r.startswith("u_x→(0, +∞) ⇒ h_x'→+") and "the DBN exists: DBN#" in r for r in rows
            ), rows
            page.fill("#pairs-consequent", "bang->2")
            page.click("#pairs-button")
            page.wait_for_function(
                "document.querySelector('#pairs-message').textContent"
                ".startsWith('422: the agent at step')",
                timeout=LONG,
            )
            page.click("#ladder-button")
            page.wait_for_selector("#ladder-table tbody tr", timeout=LONG)
            links = page.locator("#ladder-table tbody tr").all_inner_texts()
            assert len(links) == 11, links
            assert links[0].startswith("motor ⇒ hand (u_x ⇒ h_x'→+)"), links
            assert seen["errors"] == []
            assert seen["failed"] == [f"422 /api/runs/{first}/pairs"]
            origin = server + "/"
            elsewhere = [
                u
                for u in seen["requests"]
                if not u.startswith(origin) and not u.startswith(("data:", "blob:"))
            ]
            assert elsewhere == [], "requests to another origin"
            # the 3D view's websocket goes to the same origin (viser's client, proxied)
            assert {urlsplit(u).path for u in seen["websockets"]} == {
                f"/viser/{second}",
                f"/viser/{first}",
                f"/viser/{first}/6000",  # the reload opened the view at the address's step
            }
            assert all(u.startswith(server.replace("http", "ws")) for u in seen["websockets"])
        finally:
            browser.close()


@pytest.mark.slow
def test_a_live_transfer_run_from_the_form_is_followed_repaced_and_stopped(
    server, launch_chromium, wait_for
):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page, seen = watch_page(browser, server)
            page.goto(server + "/")
            page.wait_for_selector("#hidden-vars input[value='bang']", timeout=LONG)
            page.fill("input[name=name]", "from the browser")
            page.fill("input[name=steps]", "10000000")
            page.fill("input[name=evaluate_every]", "")
            page.check("#hidden-vars input[value='bang']")
            page.check("#hidden-vars input[value='z_f']")
            page.fill("input[name=reveal_at]", "5000")
            page.fill("textarea[name=params]", '{"max_plans": 4}')
            page.select_option("select[name=pace]", "2000")
            page.click("#start-button")
            page.wait_for_function(
                "document.getElementById('form-message').textContent !== ''", timeout=LONG
            )
            assert page.inner_text("#form-message") == "started run 1"
            with httpx.Client(base_url=server) as api:
                run = api.get("/api/runs/1").json()
            assert (run["config"]["hidden"], run["config"]["reveal_at"]) == (["z_f", "bang"], 5000)
            assert run["config"]["params"]["max_plans"] == 4
            assert run["pace"] == 2000.0
            page.wait_for_function(
                address_is("run=1"),
                timeout=LONG,
            )

            # a going run is followed live in the embedded viser view: its step moves on
            page.wait_for_function(
                "document.getElementById('view-frame').getAttribute('src') === '/viser/1/'",
                timeout=LONG,
            )
            view = page.frame_locator("#view-frame")
            view.get_by_label("follow live", exact=True).wait_for(timeout=LONG)
            wait_for(lambda: view.get_by_label("follow live", exact=True).is_checked(), 120, 0.25)
            step = wait_for(lambda: view_step(view), timeout=120, every=0.25)
            wait_for(lambda: (view_step(view) or 0) > step, timeout=120, every=0.25)
            # a zoom is every step chart's, survives redraws with new rows, and is in the address
            page.wait_for_function(
                "document.getElementById('chart-dbns').data?.[0]?.x?.length >= 2", timeout=LONG
            )
            points = page.evaluate("document.getElementById('chart-dbns').data[0].x.length")
            page.evaluate("Plotly.relayout('chart-dbns', {'xaxis.range': [0, 1234]})")
            page.wait_for_function(
                address_is("run=1&zoom=0-1234"),
                timeout=LONG,
            )
            page.wait_for_function(
                f"document.getElementById('chart-dbns').data[0].x.length > {points}", timeout=LONG
            )
            for chart in ("chart-dbns", "chart-speed", "chart-reward"):
                zoom = page.evaluate(f"document.getElementById('{chart}').layout.xaxis.range")
                assert zoom == [0, 1234], f"{chart} lost the zoom"
            page.reload()
            page.wait_for_function(
                "document.getElementById('chart-speed').data?.[0]?.x?.length >= 2", timeout=LONG
            )
            assert page.evaluate("document.getElementById('chart-speed').layout.xaxis.range") == [
                0,
                1234,
            ]
            page.wait_for_function(
                "document.getElementById('pace-select').value === '2000'", timeout=LONG
            )
            page.select_option("#pace-select", "")
            with httpx.Client(base_url=server) as api:
                wait_for(lambda: api.get("/api/runs/1").json()["pace"] is None, timeout=60)
            page.click("#runs tbody tr.selected button[data-action=stop]")
            page.wait_for_function(
                "document.querySelector('#runs tbody tr.selected td:nth-child(3)')"
                ".textContent === 'stopped'",
                timeout=LONG,
            )
            assert seen["errors"] == []
            assert seen["failed"] == []
            # nothing leaves the server: its own URLs, and blobs it made (viser's client workers)
            own = (server + "/", "blob:" + server + "/")
            assert [u for u in seen["requests"] if not u.startswith(own)] == []
        finally:
            browser.close()


@pytest.mark.slow
def test_a_too_many_runs_message_goes_once_there_is_room(server, launch_chromium):
    from playwright.sync_api import sync_playwright

    with httpx.Client(base_url=server) as api:
        going = [
            api.post("/api/runs", json={"steps": 10_000_000, "evaluate_every": None}).json()["id"]
            for _ in range(2)  # the test settings' budget: two processes
        ]
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page, seen = watch_page(browser, server)
            page.goto(server + "/")
            page.wait_for_selector("#hidden-vars input[value='bang']", timeout=LONG)
            page.click("#start-button")
            page.wait_for_function(
                "document.getElementById('form-message').textContent.startsWith('429: ')",
                timeout=LONG,
            )
            with httpx.Client(base_url=server) as api:
                assert api.post(f"/api/runs/{going[0]}/stop").status_code in (200, 202)
            page.wait_for_function(
                "document.getElementById('form-message').textContent === ''", timeout=LONG
            )
            with httpx.Client(base_url=server) as api:
                assert api.post(f"/api/runs/{going[1]}/stop").status_code in (200, 202)
            assert seen["errors"] == []
            assert seen["failed"] == ["429 /api/runs"]
        finally:
            browser.close()
