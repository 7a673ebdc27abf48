"""The SQLite log's schema and connections (docs/design.md, *The log*).

One database file in WAL mode, so readers read while the one writer writes. :data:`SCHEMA` is
the single source of the tables; :func:`ensure_schema` creates them (and migrates an older
log); :func:`connect` opens the file for writing or, per request, read-only.
"""

from __future__ import annotations

import contextlib
import json
import re
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import sqlite_utils

STATUSES = ("created", "running", "stopping", "finished", "stopped", "failed", "interrupted")
ACTIVE_STATUSES = ("created", "running", "stopping")

SCHEMA: dict[str, dict[str, Any]] = {
    "runs": {
        "columns": {
            "id": int,
            "name": str,
            "status": str,
            "config": str,
            "study_id": int,
            "condition": str,
            "created_at": float,
            "started_at": float,
            "finished_at": float,
            "pid": int,
            "pid_started": str,
            "viser_port": int,
            "step": int,
            "steps": int,
            "error": str,
            "checkpoint": str,
            "pace": float,
        },
        "pk": "id",
        "not_null": {"status", "config", "created_at"},
        "defaults": {"status": "created", "step": 0},
    },
    "metrics": {
        "columns": {
            "run_id": int,
            "step": int,
            "wall_time": float,
            "dbns": int,
            "plans": int,
            "actions_open": int,
            "actions_full": int,
            "actions_closed": int,
            "landmarks_total": int,
            "landmarks": str,
            "calls": str,
            "calls_total": str,
            "bang_action": int,
            "bang_calls": int,
            "bang_calls_total": int,
            "exploration_action": str,
            "plan_stack": str,
            "steps_per_second": float,
            "blocks_replaced": int,
            "falls": int,
            "block_moved_steps": int,
        },
        "pk": ("run_id", "step"),
    },
    "evaluations": {
        "columns": {
            "run_id": int,
            "step": int,
            "mean_reward": float,
            "stderr": float,
            "success_rate": float,
            "baseline_mean_reward": float,
            "baseline_stderr": float,
            "episodes": int,
            "called_episodes": int,
            "paired_difference": float,
            "paired_stderr": float,
        },
        "pk": ("run_id", "step"),
    },
    "landmark_changes": {
        "columns": {
            "id": int,
            "run_id": int,
            "step": int,
            "variable": str,
            "value": float,
            "change": str,
        },
        "pk": "id",
    },
    "action_changes": {
        "columns": {
            "id": int,
            "run_id": int,
            "step": int,
            "action": str,
            "status": str,
            "previous": str,
        },
        "pk": "id",
    },
    "structures": {
        "columns": {"run_id": int, "step": int, "structure": str, "updated_at": float},
        "pk": "run_id",
    },
    # the recorded scene (app/runs/record.py): zlib'd float32 poses and focus changes per chunk
    "scene_chunks": {
        "columns": {"run_id": int, "start": int, "count": int, "poses": bytes, "focus": bytes},
        "pk": ("run_id", "start"),
    },
}
JSON_COLUMNS = {"config", "landmarks", "calls", "calls_total", "plan_stack", "structure"}
CHILD_TABLES = (
    "metrics",
    "evaluations",
    "landmark_changes",
    "action_changes",
    "structures",
    "scene_chunks",
)
INDEXES = (("landmark_changes", ("run_id", "step")), ("action_changes", ("run_id", "step")))


class RunNotFound(LookupError):
    """No run has this id."""

    def __init__(self, run_id: int):
        super().__init__(f"run {run_id} not found")
        self.run_id = run_id


class _Database(sqlite_utils.Database):
    """Outermost transactions start with ``BEGIN IMMEDIATE``: a deferred one that reads first
    (sqlite-utils reads the table's columns before an insert) fails at once with "database is
    locked" when another process wrote in between, instead of waiting its busy timeout."""

    @contextlib.contextmanager
    def atomic(self):
        if self.conn.in_transaction:
            with super().atomic():
                yield self
            return
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self
        except BaseException:
            self.conn.rollback()
            raise
        self.conn.execute("COMMIT")


def connect(path: str | Path, readonly: bool = False) -> sqlite_utils.Database:
    """Open the log at ``path`` in WAL mode, creating it and its tables when writable."""
    path = Path(path)
    if not readonly:
        path.parent.mkdir(parents=True, exist_ok=True)
    conn = sqlite3.connect(str(path), timeout=30.0, check_same_thread=False)
    conn.execute("PRAGMA busy_timeout = 30000")
    db = _Database(conn, execute_plugins=False)
    if not readonly:
        db.enable_wal()
        db.execute("PRAGMA synchronous = NORMAL")
        ensure_schema(db)
    return db


def ensure_schema(db: sqlite_utils.Database) -> None:
    """Create any missing table or index of :data:`SCHEMA`."""
    with db.atomic():
        for name, spec in SCHEMA.items():
            db[name].create(
                spec["columns"],
                pk=spec["pk"],
                not_null=spec.get("not_null"),
                defaults=spec.get("defaults"),
                if_not_exists=True,
            )
            existing = db[name].columns_dict
            for column, kind in spec["columns"].items():
                if column not in existing:  # a log written by an older version
                    db[name].add_column(column, kind)
        _ensure_autoincrement(db, "runs")
        for table, columns in INDEXES:
            db[table].create_index(columns, if_not_exists=True)
        db["runs"].create_index(["study_id"], if_not_exists=True)


def _ensure_autoincrement(db: sqlite_utils.Database, table: str) -> None:
    """Give ``table``'s integer key AUTOINCREMENT, so an id is never handed out twice (a
    bookmark of a deleted run must not show a newer one).  A table made without it (a new one
    by sqlite-utils, or a log of an older version) is rebuilt with its rows and ids kept."""
    sql = db.execute(
        "select sql from sqlite_master where type = 'table' and name = ?", [table]
    ).fetchone()[0]
    if "AUTOINCREMENT" in sql.upper():
        return
    key = re.compile(r"(\[id\]|\"id\"|\bid\b)\s+INTEGER\s+PRIMARY\s+KEY", re.IGNORECASE)
    if not key.search(sql):
        raise RuntimeError(f"table {table} has no integer id key: {sql}")
    rebuilt = key.sub(r"\1 INTEGER PRIMARY KEY AUTOINCREMENT", sql, count=1)
    rebuilt = rebuilt.replace(f"[{table}]", f"[{table}_new]", 1).replace(
        f'"{table}"', f'"{table}_new"', 1
    )
    if f"{table}_new" not in rebuilt:
        rebuilt = re.sub(
            rf"(CREATE TABLE\s+){table}\b", rf"\1{table}_new", rebuilt, count=1, flags=re.IGNORECASE
        )
    db.execute(f"drop table if exists [{table}_new]")
    db.execute(rebuilt)
    db.execute(f"insert into [{table}_new] select * from [{table}]")
    db.execute(f"drop table [{table}]")
    db.execute(f"alter table [{table}_new] rename to [{table}]")


def _dumps(value: Any) -> str | None:
    return None if value is None else json.dumps(value, separators=(",", ":"))


def _decode(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: json.loads(v) if k in JSON_COLUMNS and v is not None else v for k, v in row.items()}
