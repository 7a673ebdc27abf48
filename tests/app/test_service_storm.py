"""A storm of live-update streams does not hurt the rest of the API: 200
clients on a live 2 000-row run, against ``qlap serve`` in its own process on 127.0.0.1.

Slow (about half a minute): ``pytest -m slow tests/app/test_service_storm.py``.  ``STORM_CLIENTS``
changes the number of clients (the measurement in the README used the default).
"""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import httpx
import pytest

from app import db as runlog
from tests.app.test_run_log import SNAPSHOT

CLIENTS = int(os.environ.get("STORM_CLIENTS", "200"))
ROWS = 2000


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def big_run(path) -> int:
    """A live run with 2 000 metrics rows of about 6 kB each (a long run's size)."""
    log = runlog.RunLog(path)
    run_id = log.create_run({"steps": 10_000_000})
    calls = {
        f"qa(x{i}, {j})": {"explore": i * j, "sub": i + j} for i in range(40) for j in range(3)
    }
    landmarks = {f"v{i}": [0.1 * k for k in range(8)] for i in range(12)}
    for step in range(1, ROWS + 1):
        log.log_metrics(
            run_id,
            {
                **SNAPSHOT,
                "step": step * 100,
                "calls": calls,
                "calls_total": calls,
                "landmarks": landmarks,
                "dbns": step,
            },
        )
        if step % 200 == 0:
            log.flush()
    log.update_run(run_id, status="running", pid=os.getpid())
    log.close()
    return run_id


def peak_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


async def storm(url: str, clients: int) -> dict[int, int]:
    """Each client reads its stream's replay (up to the last row's id) and leaves; → status
    counts."""
    limits = httpx.Limits(max_connections=clients + 10, max_keepalive_connections=0)
    async with httpx.AsyncClient(timeout=120, limits=limits) as http:

        async def one() -> int:
            async with http.stream("GET", url) as response:
                if response.status_code == 200:
                    async for line in response.aiter_lines():
                        if line == f"id: {ROWS * 100}":  # the replay's last message
                            break
                return response.status_code

        codes = await asyncio.gather(*(one() for _ in range(clients)))
    counts: dict[int, int] = {}
    for code in codes:
        counts[code] = counts.get(code, 0) + 1
    return counts


@pytest.mark.slow
def test_200_streams_leave_the_api_answering_and_memory_flat(tmp_path):
    path = tmp_path / "qlap.db"
    run_id = big_run(path)
    port = free_port()
    env = {**os.environ, "QLAP_VIEW": "0"}
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "serve",
            "--no-run",
            "--port",
            str(port),
            "--db",
            str(path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/api/runs", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.1)
        before = peak_rss_mb(server.pid)
        latencies: list[float] = []
        statuses: list[int] = []  # every poll's status, asserted below in the test's thread
        done = threading.Event()

        def poll() -> None:
            with httpx.Client(timeout=60) as http:
                while not done.is_set():
                    started = time.perf_counter()
                    statuses.append(http.get(f"{base}/api/runs/{run_id}").status_code)
                    latencies.append(time.perf_counter() - started)
                    time.sleep(0.05)

        poller = threading.Thread(target=poll)
        poller.start()
        try:
            counts = asyncio.run(storm(f"{base}/api/runs/{run_id}/events", CLIENTS))
        finally:
            done.set()
            poller.join(60)
        latencies.sort()
        p95 = latencies[int(0.95 * (len(latencies) - 1))]
        peak = peak_rss_mb(server.pid)
        print(
            f"\nstorm: {CLIENTS} clients {counts}; GET /api/runs/{run_id} n={len(latencies)} "
            f"p50 {latencies[len(latencies) // 2] * 1000:.0f} ms p95 {p95 * 1000:.0f} ms "
            f"max {latencies[-1] * 1000:.0f} ms; server peak RSS {before:.0f} → {peak:.0f} MB"
        )
        assert set(counts) <= {200, 429} and counts.get(200, 0) >= min(CLIENTS, 32)
        assert not poller.is_alive()
        # every poll answered 200 during the storm; its latency is printed, a measurement and
        # no assertion: on a loaded machine it is the machine's, not the code's
        assert statuses and set(statuses) == {200}
        assert peak < 500
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(20)
        except subprocess.TimeoutExpired:
            server.kill()
