"""Benchmark of watching live (issue 5, "Speed"): what logging and the 3D view cost a run, and
how fast the metrics endpoint answers on a long run.

1. Worker steps per second: the same run (seed, steps, no evaluation) three ways, in this one
   process, alternating, ``--repeats`` times each: ``headless`` (``RunLoop.run`` alone),
   ``logged`` (the worker, SQLite log every ``--log-every`` steps, no view), ``watched`` (the
   worker with the log and the viser view at 30 frames/s, a websocket client connected and
   reading every frame, as a browser tab would).
   Reported per wall second and per CPU second of this process (all its threads, viser's
   included): on a shared machine the wall rate swings with other people's load, the CPU rate
   much less, and it is the cost the view and the log add.
2. Latency of ``GET /api/runs/{id}/metrics`` (all rows; all rows with the dashboard's
   ``fields``; ``?since=`` the last 10 rows, as each poll asks) over
   HTTP through uvicorn on a run with ``--long-steps`` steps logged (a real run, logged every
   ``--log-every`` steps), ``--requests`` times each: median and 95th percentile.

    python app/bench/dashboard.py                      # docs/dashboard.md's numbers
    python app/bench/dashboard.py --steps 5000 --long-steps 20000 --requests 50   # quick
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

import httpx
import uvicorn
import viser
from websockets.sync.client import connect as ws_connect

from app import db as runlog
from app.db import RunLog
from app.main import create_app
from app.runs.loop import RunConfig, RunLoop
from app.runs.view import free_port
from app.runs.worker import WorkerSpec, run_worker
from app.settings import Settings


def headless(config: RunConfig) -> dict:
    """Steps per second of the bare run loop, per wall second and per CPU second."""
    cpu = time.process_time()
    loop = RunLoop(config)
    try:
        started = time.perf_counter()
        loop.run()
        wall = time.perf_counter() - started
    finally:
        loop.close()
    return {
        "steps_per_second": config.steps / wall,
        "steps_per_cpu_second": config.steps / (time.process_time() - cpu),
    }


def worker(config: RunConfig, folder: Path, log_every: int, view: bool) -> dict:
    """Steps per second of the worker (log, and the view with a connected client if ``view``)."""
    path = folder / f"bench-{time.monotonic_ns()}.db"
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.close()
    client = _ViewClient(path, run_id) if view else None
    spec = WorkerSpec(run_id, str(path), config, log_every=log_every, view=view, view_fps=30.0)
    cpu = time.process_time()
    status = run_worker(spec)
    cpu = time.process_time() - cpu
    database = runlog.connect(path, readonly=True)
    row = runlog.get_run(database, run_id)
    database.close()
    frames = client.stop() if client else 0
    assert status == "finished", row["error"]
    seconds = row["finished_at"] - row["started_at"]
    return {
        "steps_per_second": config.steps / seconds,
        "steps_per_cpu_second": config.steps / cpu,
        "view_messages": frames,
        "view_messages_per_second": frames / seconds if view else None,
    }


class _ViewClient:
    """A websocket client of the worker's viser server that reads every message it is sent."""

    def __init__(self, path: Path, run_id: int):
        self.messages = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(path, run_id), daemon=True)
        self._thread.start()

    def _run(self, path: Path, run_id: int) -> None:
        port = None
        while port is None and not self._stop.is_set():
            database = runlog.connect(path, readonly=True)
            port = runlog.get_run(database, run_id)["viser_port"]
            database.close()
            time.sleep(0.01)
        if port is None:
            return
        with ws_connect(
            f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"]
        ) as socket:
            while not self._stop.is_set():
                try:
                    socket.recv(timeout=0.2)
                    self.messages += 1
                except TimeoutError:
                    continue
                except Exception:
                    return

    def stop(self) -> int:
        self._stop.set()
        self._thread.join(5)
        return self.messages


def metrics_latency(folder: Path, long_steps: int, log_every: int, requests: int) -> dict:
    """Percentiles of the metrics endpoint over HTTP on a real run of ``long_steps`` steps."""
    path = folder / "long.db"
    config = RunConfig(steps=long_steps, evaluate_every=None, checkpoint_every=None)
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.close()
    started = time.perf_counter()
    assert (
        run_worker(WorkerSpec(run_id, str(path), config, log_every=log_every, view=False))
        == "finished"
    )
    run_seconds = time.perf_counter() - started
    settings = Settings(db_path=path, data_dir=folder, view=False)
    port = free_port()
    server = uvicorn.Server(
        uvicorn.Config(create_app(settings), host="127.0.0.1", port=port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}") as client:
            rows = client.get(f"/api/runs/{run_id}/metrics").json()
            since = rows[-11]["step"] if len(rows) > 10 else -1
            fields = (
                "step,dbns,actions_open,actions_full,actions_closed,landmarks,calls,"
                "bang_action,bang_calls,steps_per_second"
            )
            full = _timed(client, f"/api/runs/{run_id}/metrics", requests)
            dashboard = _timed(client, f"/api/runs/{run_id}/metrics?fields={fields}", requests)
            tail = _timed(client, f"/api/runs/{run_id}/metrics?since={since}", requests)
            size = len(client.get(f"/api/runs/{run_id}/metrics").content)
    finally:
        server.should_exit = True
        thread.join(10)
    return {
        "steps_logged": long_steps,
        "rows": len(rows),
        "response_bytes": size,
        "run_seconds": run_seconds,
        "all_rows_ms": full,
        "all_rows_dashboard_fields_ms": dashboard,
        "last_10_rows_ms": tail,
    }


def _timed(client: httpx.Client, url: str, requests: int) -> dict:
    times = []
    for _ in range(requests):
        started = time.perf_counter()
        response = client.get(url)
        times.append((time.perf_counter() - started) * 1000)
        assert response.status_code == 200
    times.sort()
    return {
        "median": statistics.median(times),
        "p95": times[int(0.95 * (len(times) - 1))],
        "max": times[-1],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--log-every", type=int, default=500)
    parser.add_argument("--long-steps", type=int, default=150_000)
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-latency", action="store_true")
    args = parser.parse_args(argv)
    config = RunConfig(seed=args.seed, steps=args.steps, evaluate_every=None, checkpoint_every=None)
    results: dict = {"steps": args.steps, "headless": [], "logged": [], "watched": []}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):
            results["headless"].append(headless(config))
            results["logged"].append(worker(config, Path(folder), args.log_every, False))
            results["watched"].append(worker(config, Path(folder), args.log_every, True))
            print(json.dumps({k: v[-1] for k, v in results.items() if k != "steps"}), flush=True)
        summary = _summary(results)
        if not args.skip_latency:
            summary["metrics_endpoint"] = metrics_latency(
                Path(folder), args.long_steps, args.log_every, args.requests
            )
    print(json.dumps(summary, indent=2))
    return 0


def _summary(results: dict) -> dict:
    summary: dict = {"steps": results["steps"]}
    for measure in ("steps_per_second", "steps_per_cpu_second"):
        base = statistics.median(r[measure] for r in results["headless"])
        summary[f"headless_{measure}"] = base
        for kind in ("logged", "watched"):
            value = statistics.median(r[measure] for r in results[kind])
            summary[f"{kind}_{measure}"] = value
            summary[f"{kind}_vs_headless_percent_{measure}"] = 100 * (value / base - 1)
    summary["view_messages_per_second"] = statistics.median(
        r["view_messages_per_second"] for r in results["watched"]
    )
    summary["runs"] = results
    return summary


if __name__ == "__main__":
    raise SystemExit(main())
