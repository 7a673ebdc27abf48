"""The SQLite log's schema and connections (docs/design.md, *The log*).

One database file in WAL mode, so readers read while the one writer writes. :data:`SCHEMA` is
the single source of the tables; :func:`ensure_schema` creates them (and migrates an older
log); :func:`connect` opens the file for writing or, per request, read-only.
"""

from __future__ import annotations

import contextlib
import json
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
AUTOINCREMENT = ("runs",)
"""Tables whose integer key is AUTOINCREMENT: an id is never handed out twice."""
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
    """Create any missing table, column or index of :data:`SCHEMA`, all through sqlite-utils."""
    with db.atomic():
        for name, spec in SCHEMA.items():
            if name in AUTOINCREMENT:
                _ensure_autoincrement(db, name)
            table = db.table(name)
            table.create(
                spec["columns"],
                pk=spec["pk"],
                not_null=spec.get("not_null"),
                defaults=spec.get("defaults"),
                if_not_exists=True,
            )
            existing = table.columns_dict
            for column, kind in spec["columns"].items():
                if column not in existing:  # a log written by an older version
                    table.add_column(column, kind)
        for name, columns in INDEXES:
            db.table(name).create_index(columns, if_not_exists=True)
        db.table("runs").create_index(["study_id"], if_not_exists=True)


def _ensure_autoincrement(db: sqlite_utils.Database, name: str) -> None:
    """Give table ``name``'s integer key AUTOINCREMENT, so an id is never handed out twice (a
    bookmark of a deleted run must not show a newer one).  sqlite-utils writes the table's SQL
    from :data:`SCHEMA` (its ``create_table_sql``, which takes the AUTOINCREMENT column); a
    table of an older log made without it is rebuilt so, its rows and ids kept."""
    spec = SCHEMA[name]

    def create(table: str) -> None:
        sql = db.create_table_sql(
            table,
            spec["columns"],
            pk=spec["pk"],
            not_null=spec.get("not_null"),
            defaults=spec.get("defaults"),
            _autoincrement=spec["pk"],
        )
        db.execute(sql)

    if not db.table(name).exists():
        create(name)
        return
    if "AUTOINCREMENT" in db.table(name).schema.upper():
        return
    old = db.table(name).columns_dict
    kept = ", ".join(f"[{c}]" for c in spec["columns"] if c in old)
    db.table(f"{name}_new").drop(ignore=True)
    create(f"{name}_new")
    db.execute(f"insert into [{name}_new] ({kept}) select {kept} from [{name}]")
    db.table(name).drop()
    db.rename_table(f"{name}_new", name)


def _dumps(value: Any) -> str | None:
    return None if value is None else json.dumps(value, separators=(",", ":"))


def _decode(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: json.loads(v) if k in JSON_COLUMNS and v is not None else v for k, v in row.items()}
