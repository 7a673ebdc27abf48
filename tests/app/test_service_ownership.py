"""A run belongs to a process known by pid and start time (app/runs/processes.py), so a pid
that a later, unrelated process was given never keeps a run ``running``; and a stop ends a
run within 2 s in every phase (app/runs/manager.py).  docs/design.md, *Security and
reliability*."""

from __future__ import annotations

import dataclasses
import multiprocessing
import subprocess
import sys
import time

import pytest

from app import db as runlog
from app.db import RunLog
from app.runs.processes import owner_alive, process_start


@pytest.fixture
def unrelated():
    """A live process that is no worker of ours (``sleep`` in Python)."""
    process = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    yield process
    process.kill()
    process.wait()


def test_a_process_is_known_by_its_pid_and_start_time(unrelated):
    started = process_start(unrelated.pid)
    assert started is not None and started == process_start(unrelated.pid)
    assert started != process_start()  # another process, another start
    assert owner_alive(unrelated.pid, started)
    assert not owner_alive(unrelated.pid, started + "0")  # a later process with this pid
    assert not owner_alive(unrelated.pid, None)  # an old row: the pid runs no qlap process
    assert owner_alive(*_me())
    assert not owner_alive(None, None)
    assert not owner_alive(2**40, None)


def _me() -> tuple[int, str | None]:
    import os

    return os.getpid(), process_start()


def test_a_stale_pid_never_keeps_a_run_running_after_a_restart(client_factory, unrelated):
    """A run left ``running`` by a worker killed with the server, whose pid now belongs to
    an unrelated live process, is ``interrupted`` when the next server starts, and can be
    deleted; a run whose recorded process still runs (a study's agent) stays."""
    settings, make_client = client_factory
    log = RunLog(settings.db_path)
    stale = log.create_run({"steps": 10})
    old_row = log.create_run({"steps": 10})
    owned = log.create_run({"steps": 10}, study_id=1)
    log.update_run(stale, status="running", pid=unrelated.pid, pid_started="boot:1")
    log.update_run(old_row, status="running", pid=unrelated.pid, pid_started=None)
    log.update_run(owned, status="running", pid=unrelated.pid)  # its real start time
    log.close()
    for _ in range(2):  # and again at the next restart
        with make_client() as client:
            assert client.get(f"/api/runs/{stale}").json()["status"] == "interrupted"
            assert client.get(f"/api/runs/{old_row}").json()["status"] == "interrupted"
            assert client.get(f"/api/runs/{owned}").json()["status"] == "running"
            assert client.post(f"/api/runs/{stale}/stop").status_code == 409
    with make_client() as client:
        shown = client.get(f"/api/runs/{stale}").json()
        assert shown["error"] == "the process running it was gone when the app started"
        assert client.delete(f"/api/runs/{stale}").status_code == 204
        assert client.delete(f"/api/runs/{owned}").status_code == 409  # it still runs
    assert unrelated.poll() is None  # nobody signalled the unrelated process


def test_stopping_a_run_whose_process_is_gone_marks_it_interrupted(client, app_settings, unrelated):
    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10})
    log.update_run(run_id, status="running", pid=unrelated.pid, pid_started="boot:1")
    log.close()
    stopped = client.post(f"/api/runs/{run_id}/stop")
    assert stopped.status_code == 200
    assert (stopped.json()["status"], stopped.json()["error"]) == (
        "interrupted",
        "the process running it is gone",
    )
    assert unrelated.poll() is None


def test_stopping_a_run_row_no_worker_ever_took_marks_it_interrupted(client, app_settings):
    import time as clock

    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10})
    log.update_run(run_id, created_at=clock.time() - 120)  # a server died before its spawn
    log.close()
    stopped = client.post(f"/api/runs/{run_id}/stop")
    assert (stopped.status_code, stopped.json()["status"]) == (200, "interrupted")


def test_a_study_whose_pid_was_reused_is_not_running_and_is_never_signalled(
    client, app_settings, unrelated
):
    from app.studies import study

    with study.connect(app_settings.db_path) as db:
        db["studies"].insert(
            {
                "id": 5,
                "name": "old",
                "config": "{}",
                "status": "running",
                "created": "2026-01-01T00:00:00",
                "pid": unrelated.pid,
                "pid_started": "boot:1",
            }
        )
    shown = client.get("/api/studies/5").json()
    assert (shown["status"], shown["alive"]) == ("interrupted", False)
    assert client.post("/api/studies/5/stop").status_code == 409
    assert unrelated.poll() is None  # no SIGTERM went to the pid's new owner


@pytest.fixture
def client_factory(app_settings):
    from fastapi.testclient import TestClient

    from app.main import create_app

    return app_settings, lambda: TestClient(create_app(app_settings))


def _stuck_worker(manager, phase: int):
    """A worker process that never looks at its stop event, in ``phase``."""
    from app.runs.manager import Worker
    from app.runs.worker import track

    context = multiprocessing.get_context("spawn")
    process = context.Process(target=time.sleep, args=(600,), daemon=True)
    process.start()
    track(process, None, None, context.Value("b", phase, lock=False))
    run_id = manager.log.create_run({"steps": 10})
    manager.log.update_run(run_id, status="running", pid=process.pid)
    manager._workers[run_id] = Worker(run_id, process, context.Event())
    return run_id, process


@pytest.mark.parametrize(("phase", "name"), [(0, "starting"), (1, "stepping")])
def test_a_stop_ends_a_worker_stuck_starting_or_stepping_within_2_s(app_settings, phase, name):
    """A worker in a long allocation (starting) or a long learning step (stepping) cannot
    look at its stop event: it is ended after 1.5 s, and the stop answers within its 2 s."""
    from app.runs.manager import RunManager

    manager = RunManager(app_settings)
    try:
        run_id, process = _stuck_worker(manager, phase)
        assert manager.stop(run_id) is True
        assert not process.is_alive()
        run = runlog.get_run(manager.log.db, run_id)
        assert (run["status"], run["error"]) == (
            "stopped",
            f"stopped while {name}: it did not stop within 1.5 s, so it was ended; "
            "it resumes from its last checkpoint",
        )
        assert manager.budget_used() == 0  # no worker counted any more
    finally:
        manager.shutdown(timeout=5)


def test_a_worker_writing_its_final_checkpoint_is_waited_for(app_settings, wait_for):
    from app.runs.manager import RunManager

    manager = RunManager(dataclasses.replace(app_settings, stop_timeout=3.0))
    try:
        run_id, process = _stuck_worker(manager, 2)  # finishing
        assert manager.stop(run_id) is False  # 202: still stopping
        assert process.is_alive()
        assert runlog.get_run(manager.log.db, run_id)["status"] == "stopping"
        wait_for(lambda: not process.is_alive(), timeout=30)
        wait_for(lambda: runlog.get_run(manager.log.db, run_id)["status"] == "failed")
        assert runlog.get_run(manager.log.db, run_id)["error"] == (
            "it did not stop within 3 s (QLAP_STOP_TIMEOUT) and was terminated"
        )
    finally:
        manager.shutdown(timeout=5)


def test_shutdown_ends_a_stuck_worker_too(app_settings):
    from app.runs.manager import RunManager

    manager = RunManager(app_settings)
    run_id, process = _stuck_worker(manager, 0)
    manager.shutdown()  # stop_timeout is 30 s: a stuck starter is not waited for
    assert not process.is_alive()
    log = RunLog(app_settings.db_path)
    assert runlog.get_run(log.db, run_id)["status"] == "stopped"
    log.close()
