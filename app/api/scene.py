"""``/api/runs/{id}/scene``: a run's recorded scene for the 3D timeline; ``/api/scene/geometry``:
the world's fixed bodies; ``/api/runs/{id}/pace``: a going run's cap on steps per second."""

from __future__ import annotations

from typing import Annotated

import sqlite_utils
from fastapi import APIRouter, Depends, Query

from app import db as runlog
from app.api.deps import MAX_INT, RunId, error_responses, get_db, get_manager
from app.api.models import PaceChange, Run, Scene
from app.api.runs import run_model
from app.runs.manager import RunManager
from app.runs.record import CHUNK_STEPS, MAX_READ, read_scene, scene_range
from app.runs.scene_geometry import geometry

router = APIRouter(prefix="/api", tags=["scene"], responses=error_responses())
Database = Annotated[sqlite_utils.Database, Depends(get_db)]
Manager = Annotated[RunManager, Depends(get_manager)]


@router.get("/runs/{run_id}/scene", response_model=Scene)
def scene(
    run_id: RunId,
    database: Database,
    start: Annotated[int | None, Query(ge=0, le=MAX_INT, description="first step")] = None,
    count: Annotated[int, Query(ge=1, le=MAX_READ, description="steps")] = CHUNK_STEPS,
) -> Scene:
    """Up to ``count`` recorded steps from ``start`` (default: the last ``count`` steps), with
    the run's first and last recorded step; empty columns when nothing is recorded."""
    runlog.get_run(database, run_id)
    span = scene_range(database, run_id)
    if start is None:
        start = 0 if span is None else max(span[0], span[1] - count + 1)
    data = read_scene(database, run_id, start, count)
    first, last = span if span is not None else (None, None)
    return Scene(**data, first=first, last=last)


@router.get("/scene/geometry")
def scene_geometry() -> dict:
    """The fixed bodies the 3D view draws (table on its legs, floor, the robot's torso and arm
    lengths), the hand's size and the block's depth and height, in the world's units (dm)."""
    return geometry()


@router.post("/runs/{run_id}/pace", response_model=Run)
def set_pace(run_id: RunId, body: PaceChange, manager: Manager, database: Database) -> Run:
    """Cap a going run at ``pace`` steps per second (20: the paper's real time; null or 0:
    unlimited); its worker takes it within a second.  409 when the run is not going."""
    manager.set_pace(run_id, body.pace)
    return run_model(runlog.get_run(database, run_id), manager)
