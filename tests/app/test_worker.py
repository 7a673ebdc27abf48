"""Worker processes (app/runs/worker.py) and their manager (app/runs/manager.py): every way a run
ends."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest

from app import db as runlog
from app.db import RunLog
from app.runs.loop import RunConfig
from app.runs.manager import RunManager
from app.runs.processes import pid_alive
from app.runs.worker import WorkerSpec, start_worker

LONG = RunConfig(steps=10_000_000, evaluate_every=None)


def new_run(path, config=LONG):
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.close()
    return run_id


def run_row(path, run_id):
    database = runlog.connect(path, readonly=True)
    try:
        return runlog.get_run(database, run_id)
    finally:
        database.close()


def test_stop_event_ends_the_run_with_a_checkpoint_and_a_flushed_log(tmp_path, wait_for):
    path = tmp_path / "qlap.db"
    run_id = new_run(path)
    spec = WorkerSpec(
        run_id,
        str(path),
        LONG,
        checkpoint_dir=str(tmp_path / "ck"),
        log_every=1000,
        parent_pid=os.getpid(),
    )
    process, stop_event, _ = start_worker(spec)
    wait_for(lambda: run_row(path, run_id)["step"] >= 3000)
    running = run_row(path, run_id)
    assert running["status"] == "running"
    assert running["pid"] == process.pid
    assert running["viser_port"] is None  # workers host no viser (the 3D view is app/view/)
    stop_event.set()
    process.join()  # the stop event ends it (the test's timeout otherwise)
    assert process.exitcode == 0
    row = run_row(path, run_id)
    assert row["status"] == "stopped"
    assert row["error"] is None
    assert row["checkpoint"] == str(tmp_path / "ck" / f"step-{row['step']}")
    assert (tmp_path / "ck" / f"step-{row['step']}.json").exists()
    database = runlog.connect(path, readonly=True)
    steps = [m["step"] for m in runlog.metrics(database, run_id)]
    assert steps[-1] == row["step"]
    assert steps[:3] == [1000, 2000, 3000]


def test_step_budget_ends_the_run_finished(tmp_path):
    path = tmp_path / "qlap.db"
    config = RunConfig(steps=1500, evaluate_every=None)
    run_id = new_run(path, config)
    process, _, _ = start_worker(
        WorkerSpec(
            run_id,
            str(path),
            config,
            log_every=500,
            checkpoint_dir=str(tmp_path / "ck"),
        )
    )
    process.join(60)
    row = run_row(path, run_id)
    assert (row["status"], row["step"], process.exitcode) == ("finished", 1500, 0)
    assert row["checkpoint"] == str(tmp_path / "ck" / "step-1500")
    database = runlog.connect(path, readonly=True)
    assert [m["step"] for m in runlog.metrics(database, run_id)] == [500, 1000, 1500]


def test_a_crash_marks_the_run_failed_with_its_error(tmp_path):
    path = tmp_path / "qlap.db"
    config = RunConfig(steps=100, hidden=("nose",), evaluate_every=None)
    run_id = new_run(path, config)
    process, _, _ = start_worker(WorkerSpec(run_id, str(path), config))
    process.join(60)
    row = run_row(path, run_id)
    assert row["status"] == "failed"
    assert row["error"].startswith("UnknownVariableError: unknown variable 'nose'")
    assert "Traceback" not in row["error"] and "\n" not in row["error"]  # logged, not shown


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.parametrize("evaluating", [False, True], ids=["stepping", "evaluating"])
def test_worker_exits_when_its_parent_dies(tmp_path, wait_for, evaluating):
    path = tmp_path / "qlap.db"
    run_id = new_run(path)
    evaluation = (
        "evaluate_every=200, evaluation_episodes=150" if evaluating else "evaluate_every=None"
    )
    parent = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent(f"""
        import os, time
        from app.runs.loop import RunConfig
        from app.runs.worker import WorkerSpec, start_worker
        if __name__ == "__main__":
            spec = WorkerSpec({run_id}, {str(path)!r}, RunConfig(steps=10_000_000,
                              {evaluation}), parent_pid=os.getpid(),
                              checkpoint_dir={str(tmp_path / "ck")!r})
            process, _, _ = start_worker(spec)
            time.sleep(120)
    """),
        ]
    )
    try:
        wait_for(lambda: run_row(path, run_id)["status"] == "running", timeout=60)
        worker_pid = run_row(path, run_id)["pid"]
        if evaluating:  # 200 steps take well under 0.5 s of CPU; the evaluation many seconds
            busy_from = cpu_seconds(worker_pid)
            wait_for(lambda: cpu_seconds(worker_pid) - busy_from >= 0.5)
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        wait_for(lambda: not pid_alive(worker_pid), timeout=10)  # it looks every 0.1 s
    finally:
        parent.kill()
    row = run_row(path, run_id)
    assert row["status"] == "interrupted"
    if evaluating:
        assert row["checkpoint"] == str(tmp_path / "ck" / "step-200")


def test_reader_polling_while_a_worker_writes_sees_no_lock_errors(tmp_path, wait_for):
    path = tmp_path / "qlap.db"
    run_id = new_run(path)
    process, stop_event, _ = start_worker(WorkerSpec(run_id, str(path), LONG, log_every=50))
    reader = sqlite3.connect(str(path), timeout=0)
    counts = []
    try:
        wait_for(lambda: run_row(path, run_id)["status"] == "running", timeout=60)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            counts.append(
                reader.execute(
                    "select count(*) from metrics where run_id = ?", [run_id]
                ).fetchone()[0]
            )
            reader.execute("select * from landmark_changes where run_id = ?", [run_id]).fetchall()
    finally:
        stop_event.set()
        process.join(10)
    assert len(counts) > 100
    assert counts == sorted(counts)
    assert counts[-1] > counts[0]


def test_manager_marks_a_killed_worker_failed(app_settings, wait_for):
    manager = RunManager(app_settings)
    try:
        run_id = manager.start(LONG)
        wait_for(lambda: run_row(app_settings.db_path, run_id)["status"] == "running")
        os.kill(run_row(app_settings.db_path, run_id)["pid"], signal.SIGKILL)
        wait_for(lambda: run_row(app_settings.db_path, run_id)["status"] == "failed", timeout=5)
        assert run_row(app_settings.db_path, run_id)["error"] == (
            "the worker process died (exit code -9)"
        )
        assert manager.budget_used() == 0  # no worker counted any more
    finally:
        manager.shutdown()


def test_manager_start_marks_runs_of_dead_processes_interrupted(app_settings):
    log = RunLog(app_settings.db_path)
    orphan = log.create_run(LONG.to_dict())
    log.update_run(orphan, status="running", pid=2**22 + 12345)
    log.close()
    manager = RunManager(app_settings)
    manager.shutdown()
    row = run_row(app_settings.db_path, orphan)
    assert row["status"] == "interrupted"
    assert manager.interrupted == [orphan]


def test_shutdown_stops_every_worker(app_settings, wait_for):
    manager = RunManager(app_settings)
    ids = [manager.start(LONG), manager.start(LONG)]
    wait_for(lambda: all(run_row(app_settings.db_path, i)["status"] == "running" for i in ids))
    pids = [run_row(app_settings.db_path, i)["pid"] for i in ids]
    manager.shutdown()
    assert [pid_alive(pid) for pid in pids] == [False, False]
    assert [run_row(app_settings.db_path, i)["status"] for i in ids] == ["stopped", "stopped"]


def test_a_stop_thread_reaping_after_shutdown_leaves_the_closed_log_alone(app_settings):
    """A stop request's background thread may reap after the app shut down; it must not query
    the closed log (it did, and sqlite crashed the process now and then)."""
    from threading import Event as ThreadEvent

    from app.runs.manager import Worker

    class Exited:
        exitcode = 1

        def is_alive(self):
            return False

    manager = RunManager(app_settings)
    manager.shutdown()
    manager._workers[7] = Worker(7, Exited(), ThreadEvent())
    assert manager.reap() == []
    assert list(manager._workers) == [7]


class _SlowStructureAgent:
    """An agent stand-in whose structure takes 20 ms, as a large agent's does."""

    def __init__(self):
        self.structures = 0

    def structure(self):
        self.structures += 1
        time.sleep(0.02)
        return {"actions": [{"name": "qa(x_rl, 0)", "status": "open"}], "dbns": [], "landmarks": {}}


class _LoopStandIn:
    def __init__(self):
        self.agent = _SlowStructureAgent()
        self.t = 0


def test_structure_is_taken_only_within_its_share_of_wall_time(tmp_path):
    from app.runs.worker import STRUCTURE_SHARE, Recorder
    from tests.app.test_run_log import SNAPSHOT

    assert STRUCTURE_SHARE == 0.01
    log = RunLog(tmp_path / "qlap.db")
    run_id = log.create_run({"steps": 10})
    recorder = Recorder(log, run_id)
    loop = _LoopStandIn()
    for step in range(100, 1100, 100):
        recorder.progress(loop, {**SNAPSHOT, "step": step})
    assert loop.agent.structures == 1  # 20 ms of structure buys 2 s before the next
    recorder.progress(loop, {**SNAPSHOT, "step": 1100}, final=True)
    assert loop.agent.structures == 2
    database = runlog.connect(tmp_path / "qlap.db", readonly=True)
    assert len(runlog.metrics(database, run_id)) == 11
    assert runlog.get_run(database, run_id)["step"] == 1100
    assert runlog.structure(database, run_id)["step"] == 1100
    (change,) = runlog.rows_of(database, "action_changes", run_id)
    assert (change["step"], change["action"], change["status"]) == (100, "qa(x_rl, 0)", "open")
    log.close()
