"""The SQLite log of runs (docs/design.md, *The log*): the writer any process uses, and readers.

Writers batch: :class:`RunLog` buffers metrics rows and landmark/action changes and writes each
batch in one transaction (:meth:`RunLog.flush`).  Readers open a connection per request
(:func:`connect` with ``readonly=True``).  The tables are in :mod:`app.schema`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import sqlite_utils

from app.runs.processes import process_start
from app.schema import (  # noqa: F401  (the log's names, used as app.db.X across the app)
    ACTIVE_STATUSES,
    CHILD_TABLES,
    JSON_COLUMNS,
    SCHEMA,
    STATUSES,
    RunNotFound,
    _decode,
    _dumps,
    connect,
    ensure_schema,
)

# --- the writer ---------------------------------------------------------------------------


METRICS_FIELDS = (
    "step",
    "dbns",
    "plans",
    "actions",
    "landmarks",
    "calls",
    "bang_action",
    "bang_calls",
    "exploration_action",
    "plan_stack",
    "steps_per_second",
    "blocks_replaced",
    "replacement_reasons",
    "block_moved_steps",
)
"""What a snapshot must hold to be a ``metrics`` row (:meth:`RunLoop.snapshot` has them all;
``steps_per_second`` may be None). ``calls`` is the agent's ``{"interval", "total"}`` or, with
``calls_total`` beside it, the interval's counts."""

EVALUATION_FIELDS = (
    "mean_reward",
    "stderr",
    "success_rate",
    "baseline_mean_reward",
    "baseline_stderr",
    "rewards",
    "called_episodes",
    "paired_difference",
    "paired_stderr",
)
"""What an evaluation must hold to be an ``evaluations`` row (``EvaluationResult.to_dict`` has
them all; the paired numbers are None where they cannot be computed)."""


class MissingFields(ValueError):
    """A row to log lacks fields its table needs: nothing is written (the caller's bug)."""


def _require(kind: str, data: Mapping[str, Any], fields: tuple[str, ...]) -> None:
    missing = [name for name in fields if name not in data]
    if missing:
        raise MissingFields(f"a row of {kind} needs {', '.join(missing)}; it has {sorted(data)}")


def metrics_row(run_id: int, snapshot: Mapping[str, Any]) -> dict[str, Any]:
    """One ``metrics`` row from a :meth:`RunLoop.snapshot` (docs/design.md);
    :class:`MissingFields` when a field of :data:`METRICS_FIELDS` is absent."""
    _require("metrics", snapshot, METRICS_FIELDS)
    actions = snapshot["actions"]
    landmarks = snapshot["landmarks"]
    calls = snapshot["calls"]
    calls_total = snapshot.get("calls_total")
    if calls_total is None:
        _require("metrics", calls, ("interval", "total"))
        calls, calls_total = calls["interval"], calls["total"]
    bang_calls, bang_calls_total = _interval_total(snapshot["bang_calls"])
    return {
        "run_id": run_id,
        "step": int(snapshot["step"]),
        "wall_time": time.time(),
        "dbns": _count(snapshot["dbns"]),
        "plans": _count(snapshot["plans"]),
        "actions_open": _count(actions["open"]),
        "actions_full": _count(actions["full"]),
        "actions_closed": _count(actions["closed"]),
        "landmarks_total": sum(len(values) for values in landmarks.values()),
        "landmarks": _dumps(landmarks),
        "calls": _dumps(calls),
        "calls_total": _dumps(calls_total),
        "bang_action": int(bool(snapshot["bang_action"])),
        "bang_calls": bang_calls,
        "bang_calls_total": bang_calls_total,
        "exploration_action": str(snapshot["exploration_action"]),
        "plan_stack": _dumps([str(item) for item in snapshot["plan_stack"]]),
        "steps_per_second": snapshot["steps_per_second"],
        "blocks_replaced": int(snapshot["blocks_replaced"]),
        "falls": int(snapshot["replacement_reasons"].get("fell", 0)),
        "block_moved_steps": int(snapshot["block_moved_steps"]),
    }


def _count(value: Any) -> int:
    if isinstance(value, int | float):
        return int(value)
    return len(value)


def _interval_total(value: Any) -> tuple[int, int | None]:
    if isinstance(value, Mapping):
        return int(value["interval"]), int(value["total"])
    return int(value), None


def evaluation_row(run_id: int, step: int, result: Any) -> dict[str, Any]:
    """One ``evaluations`` row from an ``EvaluationResult`` (or a mapping of its
    ``to_dict``'s fields); :class:`MissingFields` when one of :data:`EVALUATION_FIELDS` is
    absent."""
    data = result if isinstance(result, Mapping) else result.to_dict()
    _require("evaluations", data, EVALUATION_FIELDS)
    return {
        "run_id": run_id,
        "step": int(step),
        "mean_reward": data["mean_reward"],
        "stderr": data["stderr"],
        "success_rate": data["success_rate"],
        "baseline_mean_reward": data["baseline_mean_reward"],
        "baseline_stderr": data["baseline_stderr"],
        "episodes": len(data["rewards"]),
        # episodes that called qa(bang, 1), own − babbling reward by episode (null in old logs)
        "called_episodes": data["called_episodes"],
        "paired_difference": data["paired_difference"],
        "paired_stderr": data["paired_stderr"],
    }


class RunLog:
    """Writes one process's runs into the log; usable from any process (a worker, an experiment).

    ``log_*`` methods buffer; :meth:`flush` writes the buffer in one transaction.  Run rows
    (:meth:`create_run`, :meth:`update_run`, :meth:`set_status`) and evaluations are written at
    once, after flushing what was buffered, so the log never shows a status ahead of its data.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.db = connect(self.path)
        self._pending: dict[str, list[dict[str, Any]]] = {
            "metrics": [],
            "landmark_changes": [],
            "action_changes": [],
            "structures": [],
            "scene_chunks": [],
        }
        self._steps: dict[int, int] = {}

    def create_run(
        self,
        config: Mapping[str, Any],
        name: str | None = None,
        study_id: int | None = None,
        condition: str | None = None,
        steps: int | None = None,
    ) -> int:
        """Insert a run row (status ``created``) and return its id."""
        row = {
            "name": name,
            "status": "created",
            "config": _dumps(dict(config)),
            "study_id": study_id,
            "condition": condition,
            "created_at": time.time(),
            "step": 0,
            "steps": steps if steps is not None else config.get("steps"),
        }
        with self.db.atomic():
            run_id = self.db.table("runs").insert(row).last_pk
        if run_id is None:
            raise RuntimeError("sqlite gave the new run no id")
        return int(run_id)

    def update_run(self, run_id: int, **fields: Any) -> None:
        """Set columns of a run row (``pid``, ``viser_port``, ``step``, ``checkpoint`` …); a
        ``pid`` comes with its process's start time (``pid_started``), so a reused pid is
        never taken for the run's process (app/runs/processes.py)."""
        self.flush()
        if "pid" in fields and "pid_started" not in fields:
            pid = fields["pid"]
            fields["pid_started"] = process_start(pid) if pid is not None else None
        values = {k: _dumps(v) if k in JSON_COLUMNS else v for k, v in fields.items()}
        with self.db.atomic():
            self.db.table("runs").update(run_id, values)

    def set_status(self, run_id: int, status: str, error: str | None = None) -> None:
        """Move a run to ``status``, stamping ``started_at``/``finished_at`` as it goes."""
        assert status in STATUSES, status
        fields: dict[str, Any] = {"status": status}
        if status == "running":
            fields["started_at"] = time.time()
        elif status not in ACTIVE_STATUSES:
            fields["finished_at"] = time.time()
        if error is not None:
            fields["error"] = error
        self.update_run(run_id, **fields)

    def log_metrics(self, run_id: int, snapshot: Mapping[str, Any]) -> None:
        """Buffer one metrics row made from a run loop's snapshot."""
        self._pending["metrics"].append(metrics_row(run_id, snapshot))

    def log_landmark_change(
        self, run_id: int, step: int, variable: str, value: float, change: str = "added"
    ) -> None:
        """Buffer a landmark that was ``added`` to (or ``removed`` from) ``variable``."""
        self._pending["landmark_changes"].append(
            {
                "run_id": run_id,
                "step": int(step),
                "variable": variable,
                "value": float(value),
                "change": change,
            }
        )

    def log_action_change(
        self, run_id: int, step: int, action: str, status: str, previous: str | None
    ) -> None:
        """Buffer an action's move to ``status`` (``open``/``full``/``closed``/``deleted``)."""
        self._pending["action_changes"].append(
            {
                "run_id": run_id,
                "step": int(step),
                "action": action,
                "status": status,
                "previous": previous,
            }
        )

    def log_structure(self, run_id: int, step: int, structure: Mapping[str, Any]) -> None:
        """Buffer the agent's learned structure (latest only is kept)."""
        self._pending["structures"] = [
            {
                "run_id": run_id,
                "step": int(step),
                "structure": _dumps(dict(structure)),
                "updated_at": time.time(),
            }
        ]

    def log_scene(self, rows: list[dict[str, Any]]) -> None:
        """Buffer recorded scene chunks (:mod:`app.runs.record`); a chunk's newer row wins."""
        self._pending["scene_chunks"].extend(rows)

    def forget_scene(self, run_id: int, after: int) -> None:
        """Delete the recorded scene's chunks that start after step ``after`` (a resumption
        records them again)."""
        with self.db.atomic():
            self.db.execute(
                "delete from scene_chunks where run_id = ? and start > ?", [run_id, after]
            )

    def forget_after(self, run_id: int, step: int) -> None:
        """Drop what run ``run_id`` logged after ``step``: resumed from the checkpoint of that
        step, it logs it again."""
        self.flush()
        with self.db.atomic():
            for table in ("metrics", "evaluations", "landmark_changes", "action_changes"):
                self.db.execute(
                    f"delete from {table} where run_id = ? and step > ?", [run_id, step]
                )

    def log_step(self, run_id: int, step: int) -> None:
        """Buffer the run row's ``step`` (the last step logged)."""
        self._steps[run_id] = int(step)

    def log_evaluation(self, run_id: int, step: int, result: Any) -> None:
        """Write an evaluation result at once (after flushing the buffer)."""
        self.flush()
        with self.db.atomic():
            self.db.table("evaluations").upsert(
                evaluation_row(run_id, step, result), pk=("run_id", "step")
            )

    def flush(self) -> None:
        """Write everything buffered in one transaction."""
        if not any(self._pending.values()) and not self._steps:
            return
        with self.db.atomic():
            for run_id, step in self._steps.items():
                self.db.execute("update runs set step = ? where id = ?", [step, run_id])
            for table, rows in self._pending.items():
                if rows and table == "scene_chunks":  # blobs, written once: no upsert's reads
                    self.db.conn.executemany(
                        "insert or replace into scene_chunks (run_id, start, count, poses, "
                        "focus) values (:run_id, :start, :count, :poses, :focus)",
                        rows,
                    )
                elif rows and SCHEMA[table]["pk"] == "id":
                    self.db.table(table).insert_all(rows)
                elif rows:
                    self.db.table(table).upsert_all(rows, pk=SCHEMA[table]["pk"])
        for rows in self._pending.values():
            rows.clear()
        self._steps.clear()

    def discard_pending(self) -> None:
        """Drop what is buffered (after a failed write, so a last status can still go in)."""
        for rows in self._pending.values():
            rows.clear()
        self._steps.clear()

    def close(self) -> None:
        """Flush and close the connection (closed even when the flush fails)."""
        try:
            self.flush()
        finally:
            self.db.close()


# --- readers ------------------------------------------------------------------------------


def get_run(db: sqlite_utils.Database, run_id: int) -> dict[str, Any]:
    """The run row, JSON decoded; :class:`RunNotFound` when there is none."""
    rows = list(db.query("select * from runs where id = ?", [run_id]))
    if not rows:
        raise RunNotFound(run_id)
    return _decode(rows[0])


def list_runs(db: sqlite_utils.Database, study_id: int | None = None) -> list[dict[str, Any]]:
    """Every run (of one study, when given), newest first."""
    if study_id is None:
        rows = db.query("select * from runs order by id desc")
    else:
        rows = db.query("select * from runs where study_id = ? order by id desc", [study_id])
    return [_decode(row) for row in rows]


def metrics(
    db: sqlite_utils.Database, run_id: int, since: int = -1, limit: int | None = None
) -> list[dict[str, Any]]:
    """Metrics rows of a run with ``step > since``, in step order."""
    sql = "select * from metrics where run_id = ? and step > ? order by step"
    params: list[Any] = [run_id, since]
    if limit is not None:
        sql += " limit ?"
        params.append(limit)
    return [_decode(row) for row in db.query(sql, params)]


def latest_metrics(db: sqlite_utils.Database, run_id: int) -> dict[str, Any] | None:
    """A run's last metrics row, or ``None``."""
    rows = list(
        db.query("select * from metrics where run_id = ? order by step desc limit 1", [run_id])
    )
    return _decode(rows[0]) if rows else None


class UnknownColumns(ValueError):
    """A request named columns a table does not have."""

    def __init__(self, table: str, unknown: list[str]):
        known = ", ".join(SCHEMA[table]["columns"])
        super().__init__(
            f"fields: unknown column(s) {', '.join(unknown)} of {table}; known: {known}"
        )


def metrics_json(
    db: sqlite_utils.Database,
    run_id: int,
    since: int = -1,
    limit: int | None = None,
    fields: list[str] | None = None,
) -> str:
    """:func:`metrics` as a JSON array built by SQLite itself (no decoding and re-encoding of the
    JSON columns in Python: a long run's rows are large and the dashboard polls them)."""
    return metrics_batch(db, run_id, since, -1 if limit is None else limit, fields)[0]


def metrics_batch(
    db: sqlite_utils.Database,
    run_id: int,
    since: int,
    limit: int,
    fields: list[str] | None = None,
) -> tuple[str, int, int | None]:
    """Up to ``limit`` (−1: all) metrics rows with ``step > since`` as a JSON array built in
    SQLite, with their count and last step: a live-update stream's next message."""
    columns = list(SCHEMA["metrics"]["columns"])
    chosen = columns if not fields else fields
    unknown = [name for name in chosen if name not in columns]
    if unknown:
        raise UnknownColumns("metrics", unknown)
    pairs = ", ".join(
        f"'{name}', json({name})" if name in JSON_COLUMNS else f"'{name}', {name}"
        for name in chosen
    )
    sql = (
        f"select json_group_array(json_object({pairs})), count(*), max(step) from "
        "(select * from metrics where run_id = ? and step > ? order by step limit ?)"
    )
    text, count, last = db.execute(sql, [run_id, since, limit]).fetchone()
    return text, int(count), last


def rows_of(db: sqlite_utils.Database, table: str, run_id: int, since: int = -1) -> list[dict]:
    """Rows of a child table (evaluations, landmark/action changes) with ``step > since``."""
    assert table in CHILD_TABLES, table
    order = "step, id" if "id" in SCHEMA[table]["columns"] else "step"
    sql = f"select * from {table} where run_id = ? and step > ? order by {order}"
    return [_decode(row) for row in db.query(sql, [run_id, since])]


def structure(db: sqlite_utils.Database, run_id: int) -> dict[str, Any] | None:
    """The latest learned structure a run logged, with its step, or ``None``."""
    rows = list(db.query("select * from structures where run_id = ?", [run_id]))
    return _decode(rows[0]) if rows else None


def delete_run(db: sqlite_utils.Database, run_id: int) -> None:
    """Remove a run and everything it logged."""
    get_run(db, run_id)
    with db.atomic():
        for table in CHILD_TABLES:
            db.execute(f"delete from {table} where run_id = ?", [run_id])
        db.execute("delete from runs where id = ?", [run_id])


def end_active_run(db: sqlite_utils.Database, run_id: int, status: str, note: str) -> None:
    """Give run ``run_id`` the end ``status`` and its reason, if it is still active."""
    placeholders = ",".join("?" for _ in ACTIVE_STATUSES)
    with db.atomic():
        db.execute(
            f"update runs set status = ?, error = ?, finished_at = ? where id = ? and "
            f"status in ({placeholders})",
            [status, note, time.time(), run_id, *ACTIVE_STATUSES],
        )


def mark_interrupted(
    db: sqlite_utils.Database,
    is_alive: Callable[[int, str | None], bool],
    grace: float = 60.0,
) -> list[int]:
    """Mark runs left active by a process that is gone as ``interrupted``; return their ids.

    ``is_alive(pid, pid_started)`` says whether the process recorded in the row still runs
    (:func:`app.runs.processes.owner_alive`: a reused pid is not).  A run with no pid yet
    counts as gone only ``grace`` seconds after it was created: another process (a study's)
    may be between creating its row and starting it.
    """
    placeholders = ",".join("?" for _ in ACTIVE_STATUSES)
    rows = list(
        db.query(
            f"select id, pid, pid_started, created_at from runs where status in ({placeholders})",
            list(ACTIVE_STATUSES),
        )
    )
    now = time.time()
    dead = [
        row["id"]
        for row in rows
        if (row["pid"] is None and now - row["created_at"] > grace)
        or (row["pid"] is not None and not is_alive(row["pid"], row["pid_started"]))
    ]
    with db.atomic():
        for run_id in dead:
            db.table("runs").update(
                run_id,
                {
                    "status": "interrupted",
                    "finished_at": time.time(),
                    "error": "the process running it was gone when the app started",
                },
            )
    return dead
