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
    """Each variable's landmarks now, and every landmark change so far (QLAP.md §5).

    From the last metrics row (logged every interval), which is fresher than the structure.
    """
    runlog.get_run(database, run_id)
    last = runlog.latest_metrics(database, run_id)
    changes = runlog.rows_of(database, "landmark_changes", run_id)
    if last is None:
        return Landmarks(step=None, landmarks={}, changes=changes)
    return Landmarks(step=last["step"], landmarks=last["landmarks"] or {}, changes=changes)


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
