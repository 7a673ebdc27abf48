"""``/api/runs``: start, list, show, stop and delete runs (docs/design.md)."""

from __future__ import annotations

from typing import Annotated, Any

import sqlite_utils
from fastapi import APIRouter, Depends, Query, Response, status

from app import db as runlog
from app.api.deps import MAX_INT, RunId, error_responses, get_db, get_manager
from app.api.models import Run, RunCreate, Variables
from app.db import ACTIVE_STATUSES
from app.runs.loop import RunConfig, RunConfigError
from app.runs.manager import RunManager
from qlap.params import Params
from sim.variables import SENSOR_NAMES

router = APIRouter(prefix="/api", tags=["runs"], responses=error_responses())
Database = Annotated[sqlite_utils.Database, Depends(get_db)]
Manager = Annotated[RunManager, Depends(get_manager)]


def run_model(row: dict[str, Any], manager: RunManager | None = None) -> Run:
    """A run row as the API shows it, with its 3D view's address (on this server); a run whose
    worker died but whose ``failed`` could not be written yet shows ``failed`` with the
    reason."""
    reason = manager.unsettled(row["id"]) if manager is not None else None
    if reason is not None and row["status"] in ACTIVE_STATUSES:
        row = {**row, "status": "failed", "error": reason}
    return Run(**row, view_url=f"/viser/{row['id']}/")


def run_config(body: RunCreate) -> RunConfig:
    """The run loop's config for a validated request."""
    return RunConfig(
        seed=body.seed,
        steps=body.steps,
        hidden=tuple(body.hidden),
        reveal_at=body.reveal_at,
        evaluate_every=body.evaluate_every,
        evaluation_episodes=body.evaluation_episodes,
        episode_end=body.episode_end,
        params=Params().with_overrides(_agent_settings(body)),
    )


def _agent_settings(body: RunCreate) -> dict:
    """``params`` with the top-level ``action_choice`` folded in (one home: ``Params``)."""
    settings = dict(body.params)
    if body.action_choice is not None:
        given = settings.setdefault("action_choice", body.action_choice)
        if given != body.action_choice:
            raise RunConfigError(
                f"action_choice is {body.action_choice!r} but params.action_choice is "
                f"{given!r}: give one of them"
            )
    return settings


@router.post("/runs", status_code=status.HTTP_201_CREATED, response_model=Run)
def create_run(body: RunCreate, manager: Manager, database: Database) -> Run:
    """Start a run; 429 when the concurrent-run limit is reached."""
    run_id = manager.start(run_config(body), name=body.name, pace=body.pace)
    return run_model(runlog.get_run(database, run_id), manager)


@router.get("/runs", response_model=list[Run])
def list_runs(
    database: Database,
    manager: Manager,
    study_id: Annotated[int | None, Query(ge=0, le=MAX_INT)] = None,
) -> list[Run]:
    """Every run, newest first (optionally those of one study)."""
    return [run_model(row, manager) for row in runlog.list_runs(database, study_id)]


@router.get("/runs/{run_id}", response_model=Run)
def get_run(run_id: RunId, database: Database, manager: Manager) -> Run:
    """One run; 404 when unknown."""
    return run_model(runlog.get_run(database, run_id), manager)


@router.post(
    "/runs/{run_id}/stop",
    response_model=Run,
    responses={202: {"model": Run, "description": "still stopping (evaluating)"}},
)
def stop_run(run_id: RunId, manager: Manager, database: Database, response: Response) -> Run:
    """Stop a run (final checkpoint, flushed log); 409 when it is not running.

    The run reads ``stopping`` at once.  200 with status ``stopped`` once the worker has exited
    (usually well within 2 s); 202 with status ``stopping`` while it finishes an evaluation.
    """
    if manager.stop(run_id):
        return run_model(runlog.get_run(database, run_id), manager)
    response.status_code = status.HTTP_202_ACCEPTED
    return run_model({**runlog.get_run(database, run_id), "status": "stopping"}, manager)


@router.post("/runs/{run_id}/resume", response_model=Run)
def resume_run(run_id: RunId, manager: Manager, database: Database) -> Run:
    """Continue an ``interrupted``, ``failed`` or ``stopped`` run from its newest checkpoint, in
    the same row (its metrics go on from the checkpoint's step); 409 for a run in another
    state, a study's run or one with no checkpoint, 429 beyond the process budget."""
    manager.resume(run_id)
    return run_model(runlog.get_run(database, run_id), manager)


@router.delete("/runs/{run_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_run(run_id: RunId, manager: Manager) -> Response:
    """Delete a run that is not going, with its log; 409 while it runs and for a study's
    agent (it goes with its study)."""
    manager.delete(run_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/variables", response_model=Variables)
def variables() -> Variables:
    """The world's sensor variables, which a run may hide."""
    return Variables(hideable=list(SENSOR_NAMES))
