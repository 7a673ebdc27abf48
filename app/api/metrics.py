"""``/api/runs/{id}/metrics`` and friends: the development log, live updates and export."""

from __future__ import annotations

import asyncio
import csv
import io
import json
from collections.abc import AsyncIterator
from typing import Annotated, Any

import sqlite_utils
from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool

from app import db as runlog
from app.api.deps import get_db
from app.api.models import ActionChange, Evaluation, LandmarkChange, Metric
from app.db import ACTIVE_STATUSES, SCHEMA

router = APIRouter(prefix="/api/runs/{run_id}", tags=["metrics"])
Database = Annotated[sqlite_utils.Database, Depends(get_db)]
Since = Annotated[int, Query(ge=-1, description="only rows with step > since")]
EVENTS_POLL = 0.5
"""Seconds between looks at the log while a live-update stream is open."""
EVENTS_LIFETIME = 300.0
"""Seconds before a stream ends; EventSource reconnects by itself, resuming at Last-Event-ID."""


@router.get("/metrics", response_model=list[Metric])
def metrics(
    run_id: int, database: Database, since: Since = -1,
    limit: Annotated[int | None, Query(gt=0)] = None,
    fields: Annotated[str | None, Query(description="comma-separated columns; default all")] = None,
) -> Response:
    """Metrics rows with ``step > since`` (poll with the last step seen for live updates)."""
    runlog.get_run(database, run_id)
    chosen = [name.strip() for name in fields.split(",") if name.strip()] if fields else None
    body = runlog.metrics_json(database, run_id, since, limit, chosen)
    return Response(body, media_type="application/json")


@router.get("/evaluations", response_model=list[Evaluation])
def evaluations(run_id: int, database: Database, since: Since = -1) -> list[dict[str, Any]]:
    """Evaluation results (the paper's Fig. 3) with ``step > since``."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "evaluations", run_id, since)


@router.get("/landmark-changes", response_model=list[LandmarkChange])
def landmark_changes(run_id: int, database: Database, since: Since = -1) -> list[dict]:
    """Landmarks added or removed, in order."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "landmark_changes", run_id, since)


@router.get("/action-changes", response_model=list[ActionChange])
def action_changes(run_id: int, database: Database, since: Since = -1) -> list[dict]:
    """Actions' moves between open, full, closed and deleted, in order."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "action_changes", run_id, since)


@router.get("/events")
async def events(run_id: int, request: Request, since: Since = -1) -> StreamingResponse:
    """Server-sent events: ``metrics`` (new rows) and ``run`` (the run row) as they are logged."""
    path = request.app.state.settings.db_path
    await run_in_threadpool(_read, path, runlog.get_run, run_id)
    resume = request.headers.get("last-event-id")
    start = int(resume) if resume and resume.lstrip("-").isdigit() else since
    stream = _event_stream(request, path, run_id, start)
    return StreamingResponse(stream, media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


def _read(path: Any, reader: Any, *args: Any) -> Any:
    database = runlog.connect(path, readonly=True)
    try:
        return reader(database, *args)
    finally:
        database.close()


async def _event_stream(request: Request, path: Any, run_id: int, since: int
                        ) -> AsyncIterator[str]:
    closing: asyncio.Event = request.app.state.closing
    loop = asyncio.get_running_loop()
    ends = loop.time() + EVENTS_LIFETIME
    while not closing.is_set() and loop.time() < ends:
        rows = await run_in_threadpool(_read, path, runlog.metrics, run_id, since, 1000)
        run = await run_in_threadpool(_read, path, runlog.get_run, run_id)
        if rows:
            since = rows[-1]["step"]
            yield f"id: {since}\nevent: metrics\ndata: {json.dumps(rows)}\n\n"
        yield f"event: run\ndata: {json.dumps(run)}\n\n"
        if run["status"] not in ACTIVE_STATUSES and not rows:
            return
        if await request.is_disconnected():
            return
        try:
            await asyncio.wait_for(closing.wait(), EVENTS_POLL)
        except TimeoutError:
            pass


@router.get("/export.json")
def export_json(run_id: int, database: Database) -> JSONResponse:
    """Everything a run logged, as one JSON document (a download)."""
    data = {
        "run": runlog.get_run(database, run_id),
        "metrics": runlog.metrics(database, run_id),
        "evaluations": runlog.rows_of(database, "evaluations", run_id),
        "landmark_changes": runlog.rows_of(database, "landmark_changes", run_id),
        "action_changes": runlog.rows_of(database, "action_changes", run_id),
        "structure": runlog.structure(database, run_id),
    }
    headers = {"Content-Disposition": f'attachment; filename="run-{run_id}.json"'}
    return JSONResponse(data, headers=headers)


@router.get("/export.csv")
def export_csv(
    run_id: int, database: Database,
    table: Annotated[str, Query(pattern="^(metrics|evaluations)$")] = "metrics",
) -> StreamingResponse:
    """A run's metrics (or evaluations) as CSV; JSON columns stay JSON text in their cells."""
    runlog.get_run(database, run_id)
    rows = (runlog.metrics(database, run_id) if table == "metrics"
            else runlog.rows_of(database, "evaluations", run_id))
    columns = list(SCHEMA[table]["columns"])
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: json.dumps(v) if isinstance(v, dict | list) else v
                         for k, v in row.items()})
    headers = {"Content-Disposition": f'attachment; filename="run-{run_id}-{table}.csv"'}
    return StreamingResponse(iter([buffer.getvalue()]), media_type="text/csv", headers=headers)
