"""Shared fixtures."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

# --- app (issue 5): settings in a temporary folder, a TestClient, waiting on the log -------


@pytest.fixture
def app_settings(tmp_path: Path):
    """Settings whose log and checkpoints live in ``tmp_path``; small log interval, no 3D view."""
    from app.settings import Settings

    return Settings(db_path=tmp_path / "qlap.db", data_dir=tmp_path, max_runs=2, log_every=200,
                    view=False, stop_timeout=30.0)


@pytest.fixture
def client(app_settings) -> Iterator:
    """A FastAPI TestClient of the app; leaving it stops every worker it started."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(app_settings)) as test_client:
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
