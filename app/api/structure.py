"""``/api/runs/{id}/landmarks``, ``/actions``, ``/dbns``: what the agent has learned so far;
``/pairs``: why a DBN has not formed, and ``/ladder``: the chain to qa(bang, 1) link by link,
from the run's latest checkpoint."""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Annotated, Any

import sqlite_utils
from fastapi import APIRouter, Depends, HTTPException, Query, status

from app import db as runlog
from app.api.deps import MAX_INT, RunId, error_responses, get_db, get_settings
from app.api.models import Actions, Dbns, Ladder, Landmarks, Pairs
from app.runs.hierarchy import hierarchy
from app.settings import Settings

router = APIRouter(prefix="/api/runs/{run_id}", tags=["structure"], responses=error_responses())
Database = Annotated[sqlite_utils.Database, Depends(get_db)]
AppSettings = Annotated[Settings, Depends(get_settings)]
LOG = logging.getLogger("qlap.api")


def _latest(database: sqlite_utils.Database, run_id: int) -> tuple[int | None, dict[str, Any]]:
    runlog.get_run(database, run_id)
    row = runlog.structure(database, run_id)
    return (None, {}) if row is None else (row["step"], row["structure"])


@router.get("/landmarks", response_model=Landmarks)
def landmarks(run_id: RunId, database: Database) -> Landmarks:
    """Each variable's landmarks now, and every landmark change so far (§5).

    From the last metrics row (logged every interval), which is fresher than the structure.
    """
    runlog.get_run(database, run_id)
    last = runlog.latest_metrics(database, run_id)
    changes = runlog.rows_of(database, "landmark_changes", run_id)
    if last is None:
        return Landmarks.model_validate({"step": None, "landmarks": {}, "changes": changes})
    return Landmarks.model_validate(
        {"step": last["step"], "landmarks": last["landmarks"] or {}, "changes": changes}
    )


@router.get("/actions", response_model=Actions)
def actions(run_id: RunId, database: Database) -> Actions:
    """Each learned action (status, success rate, plans) and every status change (§6)."""
    step, learned = _latest(database, run_id)
    changes = runlog.rows_of(database, "action_changes", run_id)
    return Actions.model_validate(
        {"step": step, "actions": learned.get("actions") or [], "changes": changes}
    )


@router.get("/hierarchy")
def action_hierarchy(run_id: RunId, database: Database) -> dict[str, Any]:
    """The actions with their plans nested, each plan's DBN and subaction, and what each
    variable means (app/runs/hierarchy.py), from the latest logged structure."""
    step, learned = _latest(database, run_id)
    return {"step": step, **hierarchy(learned)}


@router.get("/dbns", response_model=Dbns)
def dbns(run_id: RunId, database: Database) -> Dbns:
    """The DBNs the agent holds now (§3–4)."""
    step, learned = _latest(database, run_id)
    return Dbns(step=step, dbns=learned.get("dbns") or [])


@router.get("/pairs", response_model=Pairs)
def pairs(
    run_id: RunId,
    database: Database,
    settings: AppSettings,
    consequent: Annotated[str | None, Query(max_length=200)] = None,
    antecedent: Annotated[str | None, Query(max_length=200)] = None,
    top: Annotated[int, Query(ge=1, le=500)] = 25,
    min_successes: Annotated[int, Query(ge=0, le=MAX_INT)] = 1,
) -> Pairs:
    """Why a DBN has not formed (§3): the pairs ``E1 ⇒ E2`` of the run's latest
    checkpoint for ``consequent`` (or from ``antecedent``), most probable first, each with its
    counts and the rules that keep it out (``qlap pairs``; 409 before the first checkpoint,
    422 for an event the agent does not know)."""
    from app.diagnostics.pairs import report

    row = runlog.get_run(database, run_id)
    path, agent = _latest_agent(_checkpoint_folder(row, settings), run_id)
    return Pairs(checkpoint=str(path), **report(agent, consequent, antecedent, top, min_successes))


@router.get("/ladder", response_model=Ladder)
def ladder(run_id: RunId, database: Database, settings: AppSettings) -> Ladder:
    """The chain to qa(bang, 1) link by link (``qlap ladder``): for each link, the world's
    truth on the raw readings of the agent's history, and the agent's most reliable DBN, its
    plan and the action on its effect; from the run's latest checkpoint (409 before one)."""
    from app.diagnostics.ladder import ladder as chain

    row = runlog.get_run(database, run_id)
    path, agent = _latest_agent(_checkpoint_folder(row, settings), run_id)
    return Ladder(checkpoint=str(path), **chain(agent))


_loaded: dict[str, Any] = {}
_loading = threading.Lock()


def _checkpoint_folder(row: dict, settings: Settings) -> Path:
    """Where run ``row``'s checkpoints are: the settings' folder for it, or — a study's run
    in a checkpoint store of its own folder — the folder its row names."""
    default = settings.checkpoint_root / f"run-{row['id']}"
    named = (row.get("checkpoint") or "").split("#", 1)[0]
    if default.is_dir() or not named or "://" in named:
        return default
    folder = Path(named)
    return folder if folder.is_dir() else folder.parent


def _latest_agent(folder: Path, run_id: int):
    """The agent of the newest checkpoint in ``folder``; the last one loaded is kept, so
    following a chain down (several requests on one checkpoint) loads it once."""
    from qlap.agent import Agent
    from qlap.checkpoint import CheckpointError, latest_checkpoint

    latest = latest_checkpoint(folder) if folder.is_dir() else None
    if latest is None:
        raise HTTPException(
            status.HTTP_409_CONFLICT,
            f"run {run_id} has no checkpoint yet: one is written every "
            "checkpoint_every steps and when the run stops",
        )
    with _loading:
        try:
            key = (str(latest), latest.with_suffix(".npz").stat().st_mtime_ns)
            if _loaded.get("key") != key:
                _loaded.clear()
                _loaded.update(key=key, agent=Agent.load(latest))
        except (CheckpointError, OSError, ValueError, KeyError) as error:
            LOG.warning("cannot read the checkpoint %s: %s", latest, error)
            raise HTTPException(
                status.HTTP_409_CONFLICT,
                f"cannot read run {run_id}'s checkpoint {latest.name}: {type(error).__name__}",
            ) from None
        return latest, _loaded["agent"]
