"""``/api/runs/{id}/landmarks``, ``/actions``, ``/dbns``: what the agent has learned so far."""

from __future__ import annotations

from typing import Annotated, Any

import sqlite_utils
from fastapi import APIRouter, Depends

from app import db as runlog
from app.api.deps import get_db
from app.api.models import Actions, Dbns, Landmarks

router = APIRouter(prefix="/api/runs/{run_id}", tags=["structure"])
Database = Annotated[sqlite_utils.Database, Depends(get_db)]


def _latest(database: sqlite_utils.Database, run_id: int) -> tuple[int | None, dict[str, Any]]:
    runlog.get_run(database, run_id)
    row = runlog.structure(database, run_id)
    return (None, {}) if row is None else (row["step"], row["structure"])


@router.get("/landmarks", response_model=Landmarks)
def landmarks(run_id: int, database: Database) -> Landmarks:
    """Each variable's landmarks now, and every landmark change so far (QLAP.md §5)."""
    step, learned = _latest(database, run_id)
    current = learned.get("landmarks")
    if current is None:
        last = runlog.metrics(database, run_id, since=(step or 0) - 1)
        current = last[-1]["landmarks"] if last else {}
    if isinstance(current, list):
        current = _landmarks_by_variable(current)
    changes = runlog.rows_of(database, "landmark_changes", run_id)
    return Landmarks(step=step, landmarks=current, changes=changes)


def _landmarks_by_variable(items: list[dict[str, Any]]) -> dict[str, list[float]]:
    by_variable: dict[str, list[float]] = {}
    for item in items:
        values = item.get("values", [item.get("value")])
        by_variable.setdefault(str(item.get("variable")), []).extend(
            float(v) for v in values if v is not None)
    return by_variable


@router.get("/actions", response_model=Actions)
def actions(run_id: int, database: Database) -> Actions:
    """Each learned action (status, success rate, plans) and every status change (QLAP.md §6)."""
    step, learned = _latest(database, run_id)
    changes = runlog.rows_of(database, "action_changes", run_id)
    return Actions(step=step, actions=learned.get("actions") or [], changes=changes)


@router.get("/dbns", response_model=Dbns)
def dbns(run_id: int, database: Database) -> Dbns:
    """The DBNs the agent holds now (QLAP.md §3–4)."""
    step, learned = _latest(database, run_id)
    return Dbns(step=step, dbns=learned.get("dbns") or [])
