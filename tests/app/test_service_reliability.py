"""A service that holds: ids never reused, a log that cannot
be written never leaves a run ``running`` nor kills the reaper, one process budget for runs and
studies, resume in the same row, live-update streams bounded in size and number."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing
import os
import signal
import sqlite3

import httpx

from app import db as runlog
from tests.app.test_run_log import SNAPSHOT

READONLY = "attempt to write a readonly database"


def row_of(path, run_id):
    database = runlog.connect(path, readonly=True)
    try:
        return runlog.get_run(database, run_id)
    finally:
        database.close()


# --- ids -------------------------------------------------------------------------------------


def test_run_ids_are_never_reused(tmp_path):
    log = runlog.RunLog(tmp_path / "qlap.db")
    first, second = log.create_run({}), log.create_run({})
    runlog.delete_run(log.db, second)
    assert (first, second, log.create_run({})) == (1, 2, 3)
    log.close()


def test_an_old_log_gets_autoincrement_with_its_rows_kept(tmp_path):
    import sqlite_utils

    path = tmp_path / "old.db"
    old = sqlite_utils.Database(path)
    old["runs"].create(
        runlog.SCHEMA["runs"]["columns"],
        pk="id",
        not_null=runlog.SCHEMA["runs"]["not_null"],
        defaults=runlog.SCHEMA["runs"]["defaults"],
    )
    old["runs"].insert_all(
        [
            {"id": 1, "config": "{}", "created_at": 1.0, "name": "a"},
            {"id": 7, "config": "{}", "created_at": 2.0, "name": "b"},
        ]
    )
    old.execute("delete from runs where id = 7")
    old.conn.commit()
    old.close()
    log = runlog.RunLog(path)
    sql = log.db.execute("select sql from sqlite_master where name = 'runs'").fetchone()[0]
    assert "AUTOINCREMENT" in sql
    assert [(r["id"], r["name"]) for r in runlog.list_runs(log.db)] == [(1, "a")]
    assert log.create_run({}) == 2  # 7 was gone before the migration: only ids seen since count
    runlog.delete_run(log.db, 2)
    assert log.create_run({}) == 3
    log.close()


def test_a_study_agent_is_deleted_only_with_its_study(client, app_settings):
    log = runlog.RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10}, study_id=4, condition="transfer")
    log.set_status(run_id, "finished")
    log.close()
    response = client.delete(f"/api/runs/{run_id}")
    assert response.status_code == 409
    assert response.json() == {
        "detail": f"run {run_id} is an agent of study 4; it goes with its study"
    }


# --- a log that cannot be written --------------------------------------------------------------


def test_a_log_that_cannot_be_written_never_leaves_a_run_running(client, app_settings, wait_for):
    manager = client.app.state.manager
    run = client.start_run(steps=10_000_000, evaluate_every=None)
    wait_for(lambda: client.run_status(run["id"]) == "running", timeout=60)
    pid = row_of(app_settings.db_path, run["id"])["pid"]
    manager.log.db.execute("pragma query_only = 1")  # the manager's writes fail from now on
    os.kill(pid, signal.SIGKILL)

    wait_for(lambda: client.run_status(run["id"]) == "failed")
    shown = client.get(f"/api/runs/{run['id']}").json()
    assert shown["error"] == "the worker process died (exit code -9)"
    assert row_of(app_settings.db_path, run["id"])["status"] == "running"  # not written yet
    unwritable = {"detail": f"the run log cannot be written: {READONLY}"}
    stopped = client.post(f"/api/runs/{run['id']}/stop")
    assert (stopped.status_code, stopped.json()) == (503, unwritable)
    deleted = client.delete(f"/api/runs/{run['id']}")
    assert (deleted.status_code, deleted.json()) == (503, unwritable)
    created = client.post("/api/runs", json={"steps": 100})
    assert (created.status_code, created.json()) == (503, unwritable)
    health = client.get("/api/health").json()
    assert (health["writable"], health["reason"]) == (False, READONLY)
    assert manager._reaper.is_alive()

    manager.log.db.execute("pragma query_only = 0")  # the disk has room again
    wait_for(lambda: row_of(app_settings.db_path, run["id"])["status"] == "failed")
    row = row_of(app_settings.db_path, run["id"])
    assert row["error"] == "the worker process died (exit code -9)"
    assert client.get("/api/health").json()["writable"] is True
    assert [r["id"] for r in client.get("/api/runs").json()] == [run["id"]]


def test_the_reaper_outlives_an_error(app_settings, wait_for):
    from app.runs.manager import RunManager

    manager = RunManager(app_settings)
    calls = []

    def failing_reap():
        calls.append(1)
        raise sqlite3.OperationalError("database or disk is full")

    manager.reap = failing_reap
    try:
        wait_for(lambda: len(calls) >= 3)
        assert manager._reaper.is_alive()
    finally:
        del manager.reap
        manager.shutdown()


def test_a_worker_that_cannot_log_its_failure_leaves_the_reason(tmp_path, monkeypatch):
    from app.runs import worker
    from app.runs.loop import RunConfig

    path = tmp_path / "qlap.db"
    log = runlog.RunLog(path)
    run_id = log.create_run({"steps": 10})
    log.close()

    class Broken:
        def __init__(self, *args, **kwargs):
            raise OSError(28, "No space left on device")

    def no_status(self, run_id, status, error=None):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(worker, "RunLoop", Broken)
    monkeypatch.setattr(worker.RunLog, "set_status", no_status)
    reason = multiprocessing.get_context("spawn").Array("c", worker.REASON_BYTES, lock=False)
    spec = worker.WorkerSpec(run_id, str(path), RunConfig(steps=10))
    assert worker.run_worker(spec, None, reason) == "failed"
    assert worker.failure_reason(reason) == (
        "OSError: [Errno 28] No space left on device; the log could not be written either: "
        "database or disk is full"
    )


# --- one process budget ------------------------------------------------------------------------


class FakeStudy:
    """A stand-in for a study's process: alive until ``end()``."""

    def __init__(self):
        self.code = None

    def poll(self):
        return self.code

    def end(self):
        self.code = 0


def test_runs_and_studies_share_one_process_budget(client, monkeypatch):
    from app.api import studies

    started = []

    def fake_start(settings, study_id, workers, options=None):
        started.append((study_id, workers))
        return FakeStudy()

    monkeypatch.setattr(studies, "start_process", fake_start)
    too_big = client.post(
        "/api/studies",
        json={
            "agents": 1,
            "workers": 3,
            "steps": 1000,
            "evaluate_every": 500,
            "checkpoint_every": 500,
        },
    )
    assert too_big.status_code == 429
    assert too_big.json() == {
        "detail": "0 of the 2 processes allowed (QLAP_MAX_RUNS) are in use "
        "by runs and studies; this needs 3"
    }
    body = {
        "name": "b",
        "agents": 1,
        "workers": 2,
        "steps": 1000,
        "evaluate_every": 500,
        "checkpoint_every": 500,
    }
    study = client.post("/api/studies", json=body)
    assert study.status_code == 201, study.text
    run = client.post("/api/runs", json={"steps": 100})
    assert run.status_code == 429
    assert run.json() == {
        "detail": "2 of the 2 processes allowed (QLAP_MAX_RUNS) are in use by "
        "runs and studies; this needs 1"
    }
    other = client.post("/api/studies", json={**body, "name": "c", "workers": 1})
    assert other.status_code == 429
    assert started == [(study.json()["id"], 2)]
    process = client.app.state.manager._studies[study.json()["id"]][0]
    process.end()
    assert client.get("/api/health").json()["processes"] == 0
    assert client.start_run(steps=100, evaluate_every=None)["status"] == "created"


# --- resume ------------------------------------------------------------------------------------


def test_a_stopped_run_resumes_in_the_same_row_from_its_checkpoint(client, wait_for):
    run = client.start_run(steps=10_000_000, evaluate_every=None)
    wait_for(lambda: len(client.get(f"/api/runs/{run['id']}/metrics").json()) >= 2, timeout=60)
    stopped = client.post(f"/api/runs/{run['id']}/stop").json()
    assert stopped["status"] == "stopped", stopped["error"]
    at = stopped["step"]
    assert stopped["checkpoint"].endswith(f"step-{at}")
    again = client.post(f"/api/runs/{run['id']}/stop")
    assert again.status_code == 409

    resumed = client.post(f"/api/runs/{run['id']}/resume")
    assert resumed.status_code == 200, resumed.text
    assert (resumed.json()["id"], resumed.json()["status"]) == (run["id"], "created")
    busy = client.post(f"/api/runs/{run['id']}/resume")
    assert busy.status_code == 409
    assert busy.json()["detail"].endswith(
        "only an interrupted, failed or stopped run can be resumed"
    )
    wait_for(
        lambda: client.get(f"/api/runs/{run['id']}/metrics", params={"since": at}).json(),
        timeout=60,
    )
    steps = [row["step"] for row in client.get(f"/api/runs/{run['id']}/metrics").json()]
    assert at in steps and steps == sorted(set(steps)) and steps[-1] > at
    assert client.post(f"/api/runs/{run['id']}/stop").json()["status"] == "stopped"
    assert [r["id"] for r in client.get("/api/runs").json()] == [run["id"]]


def test_what_cannot_be_resumed_is_409(client, app_settings):
    log = runlog.RunLog(app_settings.db_path)
    bare = log.create_run({"steps": 10})
    log.set_status(bare, "interrupted")
    agent = log.create_run({"steps": 10}, study_id=2, condition="transfer")
    log.set_status(agent, "interrupted")
    done = log.create_run({"steps": 10})
    log.set_status(done, "finished")
    log.close()
    answers = {run_id: client.post(f"/api/runs/{run_id}/resume") for run_id in (bare, agent, done)}
    assert {k: v.status_code for k, v in answers.items()} == {bare: 409, agent: 409, done: 409}
    assert answers[bare].json() == {"detail": f"run {bare} has no checkpoint to resume from"}
    assert answers[agent].json() == {
        "detail": f"run {agent} is an agent of study 2; resume the study"
    }
    assert client.post("/api/runs/999/resume").status_code == 404


# --- streams -----------------------------------------------------------------------------------


def events_of(text):
    found = []
    for block in text.split("\n\n"):
        fields = dict(line.split(": ", 1) for line in block.splitlines() if ": " in line)
        if fields:
            found.append(fields)
    return found


def test_a_long_replay_goes_out_in_messages_of_100_rows(client, app_settings):
    log = runlog.RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 25_000})
    for step in range(100, 25_001, 100):
        log.log_metrics(run_id, {**SNAPSHOT, "step": step, "dbns": step // 100})
    log.set_status(run_id, "finished")
    log.close()
    events = events_of(client.get(f"/api/runs/{run_id}/events").text)
    metrics = [e for e in events if e["event"] == "metrics"]
    assert [e["id"] for e in metrics] == ["10000", "20000", "25000"]
    assert [len(json.loads(e["data"])) for e in metrics] == [100, 100, 50]
    assert events[-1]["event"] == "run" and json.loads(events[-1]["data"])["status"] == "finished"
    chosen = events_of(
        client.get(
            f"/api/runs/{run_id}/events", params={"since": 24_900, "fields": "step,dbns,step"}
        ).text
    )
    assert json.loads(chosen[0]["data"]) == [{"step": 25_000, "dbns": 250}]
    bad = client.get(f"/api/runs/{run_id}/events", params={"fields": "colour"})
    assert bad.status_code == 422


def test_streams_beyond_the_limit_are_429_and_a_closed_one_frees_its_slot(
    serve_app, app_settings, wait_for
):
    settings = dataclasses.replace(app_settings, max_streams=2)
    log = runlog.RunLog(settings.db_path)
    run_id = log.create_run({"steps": 10})
    log.update_run(run_id, status="running", pid=os.getpid())  # live: its streams stay open
    log.close()
    base = serve_app(settings)
    url = f"{base}/api/runs/{run_id}/events"
    with httpx.Client(timeout=30) as http, contextlib.ExitStack() as open_streams:
        lines = []  # each stream's line iterator, kept: dropping one closes its stream
        for _ in range(2):
            stream = open_streams.enter_context(http.stream("GET", url))
            assert stream.status_code == 200
            lines.append(stream.iter_lines())
            assert next(lines[-1]) == "event: run"
        refused = http.get(url)
        assert refused.status_code == 429
        assert refused.json() == {
            "detail": "2 live-update streams already open, the most allowed "
            "(QLAP_MAX_STREAMS); poll /metrics?since=STEP instead"
        }
        assert http.get(f"{base}/api/runs/{run_id}").status_code == 200  # the rest still answers
        assert http.get(f"{base}/api/health").json()["streams"] == 2
    with httpx.Client(timeout=30) as http:
        wait_for(lambda: http.get(f"{base}/api/health").json()["streams"] == 0)
        with http.stream("GET", url) as stream:
            assert stream.status_code == 200


def test_a_study_started_elsewhere_counts_in_the_budget_by_its_running_agents(client, app_settings):
    log = runlog.RunLog(app_settings.db_path)
    for condition in ("transfer", "non-transfer"):
        agent = log.create_run({"steps": 10}, study_id=9, condition=condition)
        log.update_run(agent, status="running", pid=os.getpid())  # alive: this very process
    gone = log.create_run({"steps": 10}, study_id=9, condition="transfer")
    log.update_run(gone, status="running", pid=2**22 + 12345)  # no such process
    log.close()
    assert client.get("/api/health").json()["processes"] == 2
    refused = client.post("/api/runs", json={"steps": 100})
    assert refused.status_code == 429
    assert refused.json() == {
        "detail": "2 of the 2 processes allowed (QLAP_MAX_RUNS) are in use "
        "by runs and studies; this needs 1"
    }


def test_serve_names_a_log_it_cannot_write_instead_of_a_traceback(capsys):
    from app.cli import main

    assert main(["serve", "--db", "/proc/no-such-folder/qlap.db", "--no-run"]) == 2
    error = capsys.readouterr().err
    assert "qlap serve: error: the log /proc/no-such-folder/qlap.db cannot be written" in error
    assert "Traceback" not in error
