"""Shared fixtures."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

# --- real-browser tests: Debian's Chromium, never a downloaded browser ---------------------

CHROMIUM = Path("/usr/bin/chromium")
BROWSER_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture
def launch_chromium() -> Callable:
    """``launch(playwright)`` starts the system Chromium headless with offline-safe flags.

    Its pages and contexts bypass the app's Content-Security-Policy unless a test says
    ``bypass_csp=False``: Playwright's ``wait_for_function`` evaluates its predicate with
    ``eval``, which the policy forbids.  ``tests/app/test_service_headers.py`` loads the pages
    under their policy (no violation, no framing)."""

    def launch(playwright):
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=BROWSER_ARGS)
        for name in ("new_page", "new_context"):
            opened = getattr(browser, name)
            setattr(
                browser,
                name,
                lambda *args, _opened=opened, **kwargs: _opened(
                    *args, **{"bypass_csp": True, **kwargs}
                ),
            )
        return browser

    return launch


@pytest.fixture
def serve_app() -> Iterator[Callable]:
    """``serve(settings) -> base URL``: the FastAPI app under uvicorn on a free loopback port,
    shut down (workers included) when the test ends."""
    import uvicorn

    from app.main import create_app

    started = []

    def serve(settings) -> str:
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        app = create_app(settings)
        server = uvicorn.Server(
            uvicorn.Config(
                app, host="127.0.0.1", port=port, log_level="warning", timeout_graceful_shutdown=2
            )
        )
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        started.append((app, server, thread))
        deadline = time.monotonic() + 30
        while not server.started:
            assert time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.05)
        return f"http://127.0.0.1:{port}"

    yield serve
    for app, server, thread in started:
        app.state.begin_closing()
        server.should_exit = True
        thread.join(30)


# --- app: settings in a temporary folder, a TestClient, waiting on the log -------


@pytest.fixture
def app_settings(tmp_path: Path):
    """Settings whose log and checkpoints live in ``tmp_path``; small log interval, no 3D view."""
    from app.settings import Settings

    return Settings(
        db_path=tmp_path / "qlap.db",
        data_dir=tmp_path,
        max_runs=2,
        log_every=200,
        stop_timeout=30.0,
        allowed_hosts=("testserver",),
    )


@pytest.fixture
def client(app_settings) -> Iterator:
    """A FastAPI TestClient of the app, with ``start_run(**config)`` (the new run, asserting
    201) and ``run_status(run_id)``; leaving it stops every worker it started."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    class AppClient(TestClient):
        def start_run(self, **config) -> dict:
            response = self.post("/api/runs", json=config)
            assert response.status_code == 201, response.text
            return response.json()

        def run_status(self, run_id: int) -> str:
            return self.get(f"/api/runs/{run_id}").json()["status"]

    with AppClient(create_app(app_settings)) as test_client:
        yield test_client


def wait_for(condition: Callable[[], object], timeout: float = 30.0, every: float = 0.05):
    """Poll ``condition`` until it returns something truthy; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"condition not met within {timeout} s")


@pytest.fixture(name="wait_for")
def wait_for_fixture() -> Callable:
    """:func:`wait_for` as a fixture (test modules are not importable by name here)."""
    return wait_for


# --- saved agents (qlap probe, qlap pairs) ---------------------------------------------------


_SAVED_RUNS: dict[str, Path] = {}
"""The saved run, made once per pytest run (tmp_path_factory's base folder is per run)."""


@pytest.fixture
def saved_run(tmp_path_factory) -> Path:
    """A folder of agent checkpoints at steps 3000 and 6000 of ``qlap run --seed 2``, made on
    first use and shared by every test of this pytest run."""
    pytest.importorskip("pybullet")
    key = str(tmp_path_factory.getbasetemp())
    if key not in _SAVED_RUNS:
        _SAVED_RUNS[key] = _make_saved_run(tmp_path_factory)
    return _SAVED_RUNS[key]


def _make_saved_run(tmp_path_factory) -> Path:
    from app.cli import main

    folder = tmp_path_factory.mktemp("saved-run")
    code = main(
        [
            "run",
            "--steps",
            "6000",
            "--seed",
            "2",
            "--evaluate-every",
            "0",
            "--checkpoint-every",
            "3000",
            "--checkpoint-dir",
            str(folder),
            "--quiet",
        ]
    )
    assert code == 0
    return folder
