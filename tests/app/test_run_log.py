"""The SQLite run log (app/db.py): schema, batched writer, readers, interrupted runs."""

from __future__ import annotations

import time

import pytest

from app import db as runlog
from app.db import RunLog, RunNotFound

SNAPSHOT = {
    "step": 500,
    "dbns": 3,
    "plans": 1,
    "actions": {"open": 2, "full": 0, "closed": 1},
    "landmarks": {"h_x": [1.5], "x_rl": [-0.5, 0.0]},
    "calls": {"x_rl→(0, +∞)": {"exploration": 4, "subaction": 1}},
    "calls_total": {"x_rl→(0, +∞)": {"exploration": 9, "subaction": 2}},
    "bang_action": False,
    "bang_calls": {"interval": 0, "total": 0},
    "exploration_action": "x_rl→(0, +∞)",
    "plan_stack": ["x_rl→(0, +∞)", "u_x→(0, +∞)"],
    "steps_per_second": 812.5,
    "blocks_replaced": 2,
    "replacement_reasons": {"fell": 1, "out_of_reach": 1},
    "block_moved_steps": 37,
}


"""A complete metrics snapshot (every field of ``app.db.METRICS_FIELDS``): tests log
``{**SNAPSHOT, ...}`` with what they look at."""

EVALUATION = {
    "mean_reward": -1.5,
    "stderr": 0.2,
    "success_rate": 0.1,
    "baseline_mean_reward": -2.9,
    "baseline_stderr": 0.05,
    "rewards": [0.0] * 100,
    "called_episodes": 40,
    "paired_difference": 1.4,
    "paired_stderr": 0.3,
}
"""A complete evaluation (every field of ``app.db.EVALUATION_FIELDS``)."""


@pytest.fixture
def log(tmp_path):
    writer = RunLog(tmp_path / "qlap.db")
    yield writer
    writer.close()


def test_connect_uses_wal_and_creates_every_table(tmp_path):
    database = runlog.connect(tmp_path / "sub" / "qlap.db")
    mode = database.execute("pragma journal_mode").fetchone()[0]
    assert mode == "wal"
    assert set(database.table_names()) == {
        "runs",
        "metrics",
        "evaluations",
        "landmark_changes",
        "action_changes",
        "structures",
        "scene_chunks",
        "sqlite_sequence",
    }  # runs' ids are AUTOINCREMENT: never handed out twice
    assert database["metrics"].pks == ["run_id", "step"]
    assert "study_id" in database["runs"].columns_dict
    assert "condition" in database["runs"].columns_dict


def test_run_row_moves_through_statuses(log):
    run_id = log.create_run(
        {"seed": 3, "steps": 1000}, name="first", study_id=7, condition="transfer"
    )
    row = runlog.get_run(log.db, run_id)
    assert (row["status"], row["name"], row["study_id"], row["condition"]) == (
        "created",
        "first",
        7,
        "transfer",
    )
    assert row["config"] == {"seed": 3, "steps": 1000}
    assert row["steps"] == 1000
    log.set_status(run_id, "running")
    log.set_status(run_id, "failed", error="ValueError: boom")
    row = runlog.get_run(log.db, run_id)
    assert row["status"] == "failed"
    assert row["error"] == "ValueError: boom"
    assert row["started_at"] <= row["finished_at"]


def test_metrics_are_buffered_until_flush(log, tmp_path):
    run_id = log.create_run({"steps": 10})
    log.log_metrics(run_id, SNAPSHOT)
    reader = runlog.connect(tmp_path / "qlap.db", readonly=True)
    assert runlog.metrics(reader, run_id) == []
    log.flush()
    (row,) = runlog.metrics(reader, run_id)
    assert (row["step"], row["dbns"], row["plans"]) == (500, 3, 1)
    assert (row["actions_open"], row["actions_full"], row["actions_closed"]) == (2, 0, 1)
    assert row["landmarks_total"] == 3
    assert row["landmarks"] == {"h_x": [1.5], "x_rl": [-0.5, 0.0]}
    assert row["calls"] == {"x_rl→(0, +∞)": {"exploration": 4, "subaction": 1}}
    assert row["calls_total"]["x_rl→(0, +∞)"]["exploration"] == 9
    assert row["plan_stack"] == ["x_rl→(0, +∞)", "u_x→(0, +∞)"]
    assert (row["steps_per_second"], row["blocks_replaced"]) == (812.5, 2)
    assert (row["falls"], row["block_moved_steps"]) == (1, 37)


def test_nested_calls_interval_and_total_are_split(log):
    run_id = log.create_run({"steps": 10})
    snapshot = {k: v for k, v in SNAPSHOT.items() if k != "calls_total"}
    snapshot["calls"] = {
        "interval": {"a": {"exploration": 1, "subaction": 0}},
        "total": {"a": {"exploration": 5, "subaction": 2}},
    }
    log.log_metrics(run_id, snapshot)
    log.flush()
    (row,) = runlog.metrics(log.db, run_id)
    assert row["calls"] == {"a": {"exploration": 1, "subaction": 0}}
    assert row["calls_total"] == {"a": {"exploration": 5, "subaction": 2}}


@pytest.mark.parametrize("field", runlog.METRICS_FIELDS)
def test_a_snapshot_without_a_field_is_refused_naming_it(log, field):
    run_id = log.create_run({"steps": 10})
    with pytest.raises(runlog.MissingFields, match=f"^a row of metrics needs {field};"):
        log.log_metrics(run_id, {k: v for k, v in SNAPSHOT.items() if k != field})
    log.flush()
    assert runlog.metrics(log.db, run_id) == []


@pytest.mark.parametrize("field", runlog.EVALUATION_FIELDS)
def test_an_evaluation_without_a_field_is_refused_naming_it(log, field):
    run_id = log.create_run({"steps": 10})
    with pytest.raises(runlog.MissingFields, match=f"^a row of evaluations needs {field};"):
        log.log_evaluation(run_id, 10_000, {k: v for k, v in EVALUATION.items() if k != field})
    assert runlog.rows_of(log.db, "evaluations", run_id) == []


def test_since_returns_only_later_steps(log):
    run_id = log.create_run({"steps": 10})
    for step in (500, 1000, 1500):
        log.log_metrics(run_id, {**SNAPSHOT, "step": step})
    log.flush()
    assert [row["step"] for row in runlog.metrics(log.db, run_id, since=500)] == [1000, 1500]
    assert [row["step"] for row in runlog.metrics(log.db, run_id, since=-1, limit=1)] == [500]


def test_evaluations_changes_and_structure(log):
    run_id = log.create_run({"steps": 10})
    log.log_evaluation(
        run_id,
        10_000,
        EVALUATION,
    )
    log.log_landmark_change(run_id, 2000, "x_rl", 0.0)
    log.log_action_change(run_id, 4000, "bang→1", "open", None)
    log.log_structure(run_id, 4000, {"dbns": [{"id": 1}], "actions": [], "landmarks": {}})
    log.flush()
    (evaluation,) = runlog.rows_of(log.db, "evaluations", run_id)
    assert evaluation == {
        "run_id": run_id,
        "step": 10_000,
        "mean_reward": -1.5,
        "stderr": 0.2,
        "success_rate": 0.1,
        "baseline_mean_reward": -2.9,
        "baseline_stderr": 0.05,
        "episodes": 100,
        "called_episodes": 40,
        "paired_difference": 1.4,
        "paired_stderr": 0.3,
    }
    (landmark,) = runlog.rows_of(log.db, "landmark_changes", run_id)
    assert (landmark["variable"], landmark["value"], landmark["change"]) == ("x_rl", 0.0, "added")
    (action,) = runlog.rows_of(log.db, "action_changes", run_id)
    assert (action["action"], action["status"], action["previous"]) == ("bang→1", "open", None)
    assert runlog.structure(log.db, run_id)["structure"]["dbns"] == [{"id": 1}]


def test_unknown_run_raises_run_not_found(log):
    with pytest.raises(RunNotFound, match="run 99 not found"):
        runlog.get_run(log.db, 99)
    with pytest.raises(RunNotFound):
        runlog.delete_run(log.db, 99)


def test_delete_removes_the_run_and_its_rows(log):
    run_id = log.create_run({"steps": 10})
    log.log_metrics(run_id, SNAPSHOT)
    log.log_landmark_change(run_id, 1, "h_x", 1.0)
    log.flush()
    runlog.delete_run(log.db, run_id)
    assert runlog.list_runs(log.db) == []
    assert log.db["metrics"].count == 0
    assert log.db["landmark_changes"].count == 0


def test_runs_of_dead_processes_become_interrupted(log):
    alive = log.create_run({"steps": 10})
    dead = log.create_run({"steps": 10})
    done = log.create_run({"steps": 10})
    log.update_run(alive, pid=111, status="running")
    log.update_run(dead, pid=222, status="running")
    log.set_status(done, "finished")
    just_created = log.create_run({"steps": 10})
    long_created = log.create_run({"steps": 10})
    log.update_run(long_created, created_at=time.time() - 120)
    assert runlog.mark_interrupted(log.db, lambda pid, started: pid == 111) == [
        dead,
        long_created,
    ]
    statuses = {row["id"]: row["status"] for row in runlog.list_runs(log.db)}
    assert statuses == {
        alive: "running",
        dead: "interrupted",
        done: "finished",
        just_created: "created",
        long_created: "interrupted",
    }


def test_list_runs_of_one_study(log):
    log.create_run({"steps": 1}, study_id=1)
    second = log.create_run({"steps": 1}, study_id=2)
    assert [row["id"] for row in runlog.list_runs(log.db, study_id=2)] == [second]


def test_reader_sees_no_lock_errors_while_a_writer_commits(tmp_path):
    """A reader polling while another connection writes batches never gets 'database is locked'."""
    writer = RunLog(tmp_path / "qlap.db")
    run_id = writer.create_run({"steps": 10})
    reader = runlog.connect(tmp_path / "qlap.db", readonly=True)
    reader.conn.execute("pragma busy_timeout = 0")
    seen = []
    for batch in range(200):
        writer.log_metrics(run_id, {**SNAPSHOT, "step": batch})
        writer.log_landmark_change(run_id, batch, "h_x", float(batch))
        writer.db.conn.execute("begin immediate")  # hold the write lock while the reader reads
        try:
            seen.append(len(runlog.metrics(reader, run_id)))
        finally:
            writer.db.conn.execute("commit")
        writer.flush()
    assert seen[-1] == 199
    writer.close()


def test_a_log_from_an_older_schema_gains_the_new_columns(tmp_path):
    old = runlog.connect(tmp_path / "qlap.db")
    old.execute("alter table metrics drop column bang_action")
    old.close()
    database = runlog.connect(tmp_path / "qlap.db")
    assert "bang_action" in database["metrics"].columns_dict


def test_an_evaluation_result_logs_its_paired_difference(log):
    from qlap.evaluation import EvaluationResult

    run_id = log.create_run({"steps": 10})
    result = EvaluationResult(
        step=20_000,
        episodes=2,
        mean_reward=4.0,
        stderr=6.0,
        success_rate=0.5,
        rewards=(9.0, -1.0),
        steps=(100, 100),
        baseline_mean_reward=-1.0,
        baseline_stderr=0.0,
        baseline_success_rate=0.0,
        baseline_rewards=(-1.0, -1.0),
        has_task_action=True,
        seed=0,
        task_calls=(3, 0),
    )
    log.log_evaluation(run_id, 20_000, result)
    log.flush()
    (row,) = runlog.rows_of(log.db, "evaluations", run_id)
    assert (row["called_episodes"], row["paired_difference"], row["paired_stderr"]) == (1, 5.0, 5.0)
