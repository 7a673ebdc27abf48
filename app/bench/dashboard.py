"""Benchmark of watching a run in a real browser (docs/dashboard.md, *Costs, measured*).

Makes a real run of ``--long-steps`` steps (no evaluation), serves the app under uvicorn on a
free loopback port and drives Debian's Chromium (Playwright) against it:

1. **Cold load** of ``/?run=ID``, ``--loads`` times, each in a fresh browser context (no cache):
   first paint and first contentful paint (the browser's paint timing), the first chart drawn
   with data (``document.body.dataset.firstChart``, set by charts.js), and the embedded 3D view
   showing its first step (viser's panel, polled from here every 50 ms): milliseconds from
   navigation start; median and worst.
2. **Playback** in viser's client (``/viser/ID/``) at each speed of its menu: the steps per
   second the panel's step really advanced over ``--play-seconds`` of wall time, beside the
   speed asked, and what the view itself says it shows.
3. **Follow live**: a run paced at ``--live-pace`` steps/s followed for twice
   ``--play-seconds``: how far the step the tab's timeline sent is behind the newest recorded
   step, in seconds of the run (median, worst), sampled every 0.1 s; the record itself trails
   the worker by at most :data:`app.runs.record.WRITE_EVERY`.
4. The metrics endpoint's latency on the long run (all rows, the dashboard's fields, a tail).

    qlap bench dashboard                                  # docs/dashboard.md's numbers
    qlap bench dashboard --long-steps 20000 --loads 3     # quick

Sleeping is right here (this measures time; tests never do).
"""

from __future__ import annotations

import argparse
import json
import re
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx
import uvicorn

from app.db import RunLog
from app.main import create_app
from app.runs.loop import RunConfig
from app.runs.record import WRITE_EVERY, scene_range
from app.runs.worker import WorkerSpec, run_worker
from app.schema import connect
from app.settings import Settings

CHROMIUM = "/usr/bin/chromium"
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
SPEEDS = ("1× (real time, 20 steps/s)", "10× (200 steps/s)", "100× (2 000 steps/s)")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def long_run(path: Path, steps: int, log_every: int) -> tuple[int, float]:
    config = RunConfig(steps=steps, evaluate_every=None, checkpoint_every=None)
    log = RunLog(path)
    run_id = log.create_run(config.to_dict(), name=f"bench {steps}")
    log.close()
    started = time.perf_counter()
    assert run_worker(WorkerSpec(run_id, str(path), config, log_every=log_every)) == "finished"
    return run_id, time.perf_counter() - started


def shown_step(frame) -> int | None:
    found = re.search(r"^step ([\d,]+)$", frame.locator("body").inner_text(), re.M)
    return int(found.group(1).replace(",", "")) if found else None


def until(condition, timeout: float = 120.0, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every)
    raise TimeoutError("condition not met")


def cold_loads(browser, base: str, run_id: int, loads: int) -> dict:
    rows = []
    for _ in range(loads):
        context = browser.new_context(viewport={"width": 1366, "height": 768})
        page = context.new_page()
        started = time.perf_counter()
        page.goto(f"{base}/?run={run_id}", wait_until="commit")
        view = page.frame_locator("#view-frame")
        until(lambda view=view: shown_step(view) is not None)
        view_ms = (time.perf_counter() - started) * 1000
        until(lambda page=page: page.evaluate("document.body.dataset.firstChart || ''"))
        paints = page.evaluate(
            "Object.fromEntries(performance.getEntriesByType('paint')"
            ".map(e => [e.name, e.startTime]))"
        )
        rows.append(
            {
                "first_paint_ms": paints.get("first-paint"),
                "first_contentful_paint_ms": paints.get("first-contentful-paint"),
                "first_chart_ms": float(page.evaluate("document.body.dataset.firstChart")),
                "view_first_step_ms": view_ms,
            }
        )
        print(json.dumps(rows[-1]), flush=True)
        context.close()
    return {key: _spread([row[key] for row in rows]) for key in rows[0]} | {"loads": rows}


def playback(browser, base: str, run_id: int, seconds: float) -> list[dict]:
    page = browser.new_page(viewport={"width": 1366, "height": 768})
    page.goto(f"{base}/viser/{run_id}/0/")
    until(lambda: shown_step(page) == 0)
    results = []
    for speed in SPEEDS:
        page.get_by_label("speed", exact=True).click()
        page.get_by_role("option", name=speed, exact=True).click()
        start_step = shown_step(page)
        page.get_by_role("button", name="▶ play").click()
        until(lambda start_step=start_step: (shown_step(page) or 0) > start_step)
        first, begun = shown_step(page), time.perf_counter()
        time.sleep(seconds)
        last, ended = shown_step(page), time.perf_counter()
        said = re.search(r"showing ([\d,]+) steps/s \((\d+) frames/s\)", page.inner_text("body"))
        page.get_by_role("button", name="❚❚ pause").click()
        wanted = re.search(r"([\d ]+) steps/s", speed)
        if wanted is None or first is None or last is None:
            raise RuntimeError(f"the dashboard shows no step or speed ({speed!r})")
        asked = float(wanted.group(1).replace(" ", ""))
        results.append(
            {
                "speed": speed,
                "asked_steps_per_second": asked,
                "shown_steps_per_second": (last - first) / (ended - begun),
                "view_says_steps_per_second": int(said.group(1).replace(",", "")) if said else None,
                "view_says_frames_per_second": int(said.group(2)) if said else None,
            }
        )
        print(json.dumps(results[-1]), flush=True)
        page.get_by_label("go to step", exact=True).fill("0")
        page.get_by_role("button", name="go", exact=True).click()
        until(lambda: shown_step(page) == 0)
    page.close()
    return results


def follow_live(browser, base: str, api: httpx.Client, app, pace: float, seconds: float) -> dict:
    """How far a tab following a paced live run is behind its newest recorded step: the step
    its timeline last sent (read in this process, app/view/timeline.py) against the log's."""
    run = api.post(
        "/api/runs", json={"steps": 10_000_000, "evaluate_every": None, "pace": pace}
    ).json()
    page = browser.new_page(viewport={"width": 1366, "height": 768})
    database = connect(app.state.settings.db_path, readonly=True)
    try:
        page.goto(f"{base}/viser/{run['id']}/")

        def timeline():
            view = getattr(app.state, "scene_view", None)
            found = [t for t in (view.timelines.values() if view else []) if t.run is not None]
            return next((t for t in found if t.run["id"] == run["id"] and t.step), None)

        watched = until(timeline)
        lags = []
        ended = time.monotonic() + seconds
        while time.monotonic() < ended:
            span = scene_range(database, run["id"])
            if span is not None and watched.step is not None:
                lags.append(max(0, span[1] - watched.step) / pace)
            time.sleep(0.1)
    finally:
        database.close()
        page.close()
        api.post(f"/api/runs/{run['id']}/stop")
    return {
        "pace_steps_per_second": pace,
        "behind_newest_recorded_seconds": _spread(lags),
        "record_trails_worker_at_most_seconds": WRITE_EVERY,
        "samples": len(lags),
    }


def metrics_latency(api: httpx.Client, run_id: int, requests: int) -> dict:
    rows = api.get(f"/api/runs/{run_id}/metrics").json()
    since = rows[-11]["step"] if len(rows) > 10 else -1
    fields = "step,dbns,actions_open,actions_full,actions_closed,landmarks,calls,steps_per_second"
    return {
        "rows": len(rows),
        "all_rows_ms": _timed(api, f"/api/runs/{run_id}/metrics", requests),
        "dashboard_fields_ms": _timed(api, f"/api/runs/{run_id}/metrics?fields={fields}", requests),
        "last_10_rows_ms": _timed(api, f"/api/runs/{run_id}/metrics?since={since}", requests),
    }


def _timed(client: httpx.Client, url: str, requests: int) -> dict:
    times = []
    for _ in range(requests):
        started = time.perf_counter()
        assert client.get(url).status_code == 200
        times.append((time.perf_counter() - started) * 1000)
    return _spread(times)


def _spread(values: list) -> dict:
    values = sorted(v for v in values if v is not None)
    if not values:
        return {"median": None, "max": None}
    return {"median": round(statistics.median(values), 3), "max": round(values[-1], 3)}


def main(argv: list[str] | None = None) -> int:
    from playwright.sync_api import sync_playwright

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--long-steps", type=int, default=150_000)
    parser.add_argument("--log-every", type=int, default=500)
    parser.add_argument("--loads", type=int, default=5)
    parser.add_argument("--play-seconds", type=float, default=5.0)
    parser.add_argument("--live-pace", type=float, default=200.0)
    parser.add_argument("--requests", type=int, default=50)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.db"
        run_id, run_seconds = long_run(path, args.long_steps, args.log_every)
        print(json.dumps({"run_steps": args.long_steps, "run_seconds": run_seconds}), flush=True)
        settings = Settings(db_path=path, data_dir=Path(folder), max_runs=2)
        port = free_port()
        app = create_app(settings)
        server = uvicorn.Server(
            uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
        )
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        until(lambda: server.started, 60)
        base = f"http://127.0.0.1:{port}"
        summary: dict = {"run_steps": args.long_steps, "run_seconds": round(run_seconds, 1)}
        try:
            with sync_playwright() as playwright, httpx.Client(base_url=base) as api:
                browser = playwright.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
                try:
                    summary["cold_load"] = cold_loads(browser, base, run_id, args.loads)
                    summary["playback"] = playback(browser, base, run_id, args.play_seconds)
                    summary["follow_live"] = follow_live(
                        browser, base, api, app, args.live_pace, args.play_seconds * 2
                    )
                finally:
                    browser.close()
                summary["metrics_endpoint"] = metrics_latency(api, run_id, args.requests)
        finally:
            server.should_exit = True
            thread.join(30)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
