"""The 3D view in a real browser: viser's client through the dashboard's one port.

A finished run and a live one (paced to real time).  The dashboard embeds viser's client for
the selected run; the finished run opens at its last step; moving the slider and going to a
step show the block where the record has it; a second tab follows the live run while the
first stays where it was; a finished run's .viser recording plays in viser's client.  Every
request and websocket goes to the one origin.  Waits are on conditions, never on time (viser's
page forbids string evaluation, so conditions are polled from Python or waited on with
locators).
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

CHROMIUM = Path("/usr/bin/chromium")
SCREENSHOT_DIR = Path(__file__).resolve().parents[2] / "out" / "tests"
LONG = 120_000  # ms

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed"),
]


def panel_text(frame) -> str:
    """The text of viser's panel (the timeline's markdown included)."""
    return frame.locator("body").inner_text()


def shown_step(frame) -> int | None:
    found = re.search(r"^step ([\d,]+)$", panel_text(frame), re.M)
    return int(found.group(1).replace(",", "")) if found else None


def block_text(scene: dict) -> str:
    """How the timeline writes the block's place at the one step of ``scene``."""
    return f"at x {scene['x'][0]:.3f}, y {scene['y'][0]:.3f}, z {scene['z'][0]:.3f}"


def test_finished_and_live_runs_in_viser_through_the_one_port(
    app_settings, serve_app, launch_chromium, wait_for
):
    from playwright.sync_api import sync_playwright

    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    server = serve_app(app_settings)
    api = httpx.Client(base_url=server)
    done = api.post("/api/runs", json={"steps": 1500, "evaluate_every": None, "name": "done"})
    finished = done.json()["id"]
    wait_for(lambda: api.get(f"/api/runs/{finished}").json()["status"] == "finished", 240)
    live = api.post(
        "/api/runs", json={"steps": 100_000, "evaluate_every": None, "pace": 20, "name": "live"}
    ).json()["id"]
    scene = api.get(f"/api/runs/{finished}/scene", params={"start": 0, "count": 1501}).json()
    poses = list(zip(scene["x"], scene["y"], strict=True))
    moved = next(i for i in range(len(poses)) if poses[i] != poses[-1] and i > 0)

    def until(condition):
        return wait_for(condition, timeout=120, every=0.25)

    def at(step: int) -> dict:
        return api.get(f"/api/runs/{finished}/scene", params={"start": step, "count": 1}).json()

    with sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page(viewport={"width": 1366, "height": 768})
            seen = {"requests": [], "websockets": [], "errors": []}
            page.on("request", lambda request: seen["requests"].append(request.url))
            page.on("websocket", lambda socket: seen["websockets"].append(socket.url))
            page.on("pageerror", lambda error: seen["errors"].append(str(error)))
            page.goto(f"{server}/?run={finished}")
            frame_element = page.locator("#view-frame")
            frame_element.wait_for(timeout=LONG)
            wait_for(lambda: frame_element.get_attribute("src") == f"/viser/{finished}/", 60)
            view = page.frame_locator("#view-frame")
            # viser's client draws into its canvas; a finished run opens at its last step
            view.locator("canvas").first.wait_for(timeout=LONG)
            until(lambda: shown_step(view) == 1500)
            assert f"run {finished}: done, finished; recorded steps 0–1,500" in panel_text(view)
            assert block_text(at(1500)) in panel_text(view)
            page.screenshot(path=str(SCREENSHOT_DIR / "view-dashboard.png"))

            # the slider to its start: the block where the record has it at step 0
            view.get_by_role("slider").first.focus()
            page.keyboard.press("Home")
            until(lambda: shown_step(view) == 0)
            assert block_text(at(0)) in panel_text(view)
            # go to a step where the block is elsewhere than at the end
            view.get_by_label("go to step", exact=True).fill(str(moved))
            view.get_by_role("button", name="go", exact=True).click()
            until(lambda: shown_step(view) == moved)
            assert block_text(at(moved)) in panel_text(view)
            assert block_text(at(moved)) != block_text(at(1500))

            # a second tab on the live run follows it; the first stays where it was
            other = browser.new_page(viewport={"width": 1200, "height": 800})
            other.on("websocket", lambda socket: seen["websockets"].append(socket.url))
            other.on("pageerror", lambda error: seen["errors"].append(str(error)))
            other.goto(f"{server}/viser/{live}/")
            other.locator("canvas").first.wait_for(timeout=LONG)
            first = until(lambda: shown_step(other))
            assert other.get_by_label("follow live", exact=True).is_checked()
            until(lambda: (shown_step(other) or 0) > first + 20)  # 20 steps: ~1 s of the run
            going = api.get(f"/api/runs/{live}").json()["step"]
            until(lambda: (shown_step(other) or 0) >= going)  # it keeps up with the run
            assert f"run {live}: live, running" in panel_text(other)
            assert shown_step(view) == moved
            other.close()

            # a finished run's recording plays in viser's client
            recording = api.get(f"/api/runs/{finished}/export.viser", params={"every": 50})
            assert recording.status_code == 200
            player = browser.new_page(viewport={"width": 1000, "height": 700})
            player.on("pageerror", lambda error: seen["errors"].append(str(error)))
            player.goto(f"{server}/viser/?playbackPath=/api/runs/{finished}/export.viser")
            player.locator("canvas").first.wait_for(timeout=LONG)
            player.close()
        finally:
            browser.close()
            api.post(f"/api/runs/{live}/stop")
            api.close()
    assert seen["errors"] == []
    origin = urlsplit(server).netloc
    # viser's client unpacks itself into data: and blob: URLs; nothing goes to another host
    elsewhere = [
        url
        for url in seen["requests"]
        if urlsplit(url).scheme not in ("data", "blob") and urlsplit(url).netloc != origin
    ]
    assert elsewhere == []
    sockets = {urlsplit(url)._replace(netloc="").geturl() for url in seen["websockets"]}
    assert sockets == {f"ws:///viser/{finished}", f"ws:///viser/{live}"}
    assert all(urlsplit(url).netloc == origin for url in seen["websockets"])
