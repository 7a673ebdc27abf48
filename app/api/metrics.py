"""``/api/runs/{id}/metrics`` and friends: the development log, live updates and export."""

from __future__ import annotations

import asyncio
import csv
import io
import json
import re
from collections.abc import AsyncIterator, Callable
from typing import Annotated, Any

import anyio
import sqlite_utils
from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response, status
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.background import BackgroundTask

from app import db as runlog
from app.api.deps import MAX_INT, RunId, Step, error_responses, get_db
from app.api.models import ActionChange, Evaluation, LandmarkChange, Metric
from app.db import ACTIVE_STATUSES, SCHEMA

router = APIRouter(prefix="/api/runs/{run_id}", tags=["metrics"], responses=error_responses())
Database = Annotated[sqlite_utils.Database, Depends(get_db)]
Since = Step
EVENTS_POLL = 0.5
"""Seconds between looks at the log while a live-update stream is open."""
EVENTS_LIFETIME = 300.0
"""Seconds before a stream ends; EventSource reconnects by itself, resuming at Last-Event-ID."""
EVENTS_BATCH = 100
"""Most metrics rows in one ``metrics`` event: a stream's replay of a long run goes out in
messages of this size, each built by SQLite (as ``/metrics`` is), one after the other as the
client takes them, so a stream holds about one message in memory."""
STREAM_THREADS = 4
"""Threads the streams share for their reads, apart from the other requests' threads: a storm
of streams waits for these, never for the threads that answer the rest of the API."""
MAX_FIELDS_TEXT = 2000
"""Longest ``fields`` query accepted."""
_EVENT_ID = re.compile(r"-?[0-9]{1,18}")


def _fields(fields: str | None) -> list[str] | None:
    """``fields`` → distinct column names in their first order (``None``: all)."""
    if not fields:
        return None
    return list(dict.fromkeys(name.strip() for name in fields.split(",") if name.strip())) or None


Fields = Annotated[
    str | None,
    Query(max_length=MAX_FIELDS_TEXT, description="comma-separated columns; default all"),
]


@router.get("/metrics", response_model=list[Metric])
def metrics(
    run_id: RunId,
    database: Database,
    since: Since = -1,
    limit: Annotated[int | None, Query(gt=0, le=MAX_INT)] = None,
    fields: Fields = None,
) -> Response:
    """Metrics rows with ``step > since`` (poll with the last step seen for live updates)."""
    runlog.get_run(database, run_id)
    body = runlog.metrics_json(database, run_id, since, limit, _fields(fields))
    return Response(body, media_type="application/json")


@router.get("/evaluations", response_model=list[Evaluation])
def evaluations(run_id: RunId, database: Database, since: Since = -1) -> list[dict[str, Any]]:
    """Evaluation results (the paper's Fig. 3) with ``step > since``."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "evaluations", run_id, since)


@router.get("/landmark-changes", response_model=list[LandmarkChange])
def landmark_changes(run_id: RunId, database: Database, since: Since = -1) -> list[dict]:
    """Landmarks added or removed, in order."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "landmark_changes", run_id, since)


@router.get("/action-changes", response_model=list[ActionChange])
def action_changes(run_id: RunId, database: Database, since: Since = -1) -> list[dict]:
    """Actions' moves between open, full, closed and deleted, in order."""
    runlog.get_run(database, run_id)
    return runlog.rows_of(database, "action_changes", run_id, since)


class StreamSlots:
    """The count of open live-update streams, at most ``limit`` (``QLAP_MAX_STREAMS``)."""

    def __init__(self, limit: int):
        self.limit = limit
        self.open = 0
        self.limiter = anyio.CapacityLimiter(STREAM_THREADS)

    def take(self) -> Callable[[], None]:
        """A slot's release (idempotent); 429 when all are taken."""
        if self.open >= self.limit:
            raise HTTPException(
                status.HTTP_429_TOO_MANY_REQUESTS,
                f"{self.limit} live-update streams already open, the most "
                "allowed (QLAP_MAX_STREAMS); poll /metrics?since=STEP instead",
            )
        self.open += 1
        released = False

        def release() -> None:
            nonlocal released
            if not released:
                released = True
                self.open -= 1

        return release


def stream_slots(request: Request) -> StreamSlots:
    state = request.app.state
    if getattr(state, "stream_slots", None) is None:
        state.stream_slots = StreamSlots(state.settings.max_streams)
    return state.stream_slots


@router.get(
    "/events",
    responses={
        200: {
            "description": "server-sent events: `metrics` (a JSON array of rows, `id:` its last "
            "step) and `run` (the run row)",
            "content": {"text/event-stream": {}},
        }
    },
)
async def events(
    run_id: RunId, request: Request, since: Since = -1, fields: Fields = None
) -> StreamingResponse:
    """Server-sent events: ``metrics`` (new rows, at most 100 an event) and ``run`` (the run
    row) as they are logged; 429 when ``QLAP_MAX_STREAMS`` streams are open."""
    slots = stream_slots(request)
    path = request.app.state.settings.db_path
    chosen = _fields(fields)
    await _in_thread(slots, _read, path, runlog.get_run, run_id)
    if chosen:
        await _in_thread(slots, _read, path, runlog.metrics_batch, run_id, 0, 0, chosen)
    resume = request.headers.get("last-event-id", "")
    start = int(resume) if _EVENT_ID.fullmatch(resume) else since
    release = slots.take()
    stream = _event_stream(request, slots, release, path, run_id, start, chosen)
    return StreamingResponse(
        stream,
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        background=BackgroundTask(release),
    )


def _read(path: Any, reader: Any, *args: Any) -> Any:
    database = runlog.connect(path, readonly=True)
    try:
        return reader(database, *args)
    finally:
        database.close()


def _look(
    path: Any, run_id: int, since: int, fields: list[str] | None
) -> tuple[str, int, int | None, dict[str, Any]]:
    """One look at the log for a stream: its next metrics message and the run row."""
    database = runlog.connect(path, readonly=True)
    try:
        text, count, last = runlog.metrics_batch(database, run_id, since, EVENTS_BATCH, fields)
        run = runlog.get_run(database, run_id)
        return text, count, last, run
    finally:
        database.close()


async def _in_thread(slots: StreamSlots, function: Callable, *args: Any) -> Any:
    return await anyio.to_thread.run_sync(lambda: function(*args), limiter=slots.limiter)


async def _event_stream(
    request: Request,
    slots: StreamSlots,
    release: Callable[[], None],
    path: Any,
    run_id: int,
    since: int,
    fields: list[str] | None,
) -> AsyncIterator[str]:
    closing: asyncio.Event = request.app.state.closing
    loop = asyncio.get_running_loop()
    ends = loop.time() + EVENTS_LIFETIME
    try:
        while not closing.is_set() and loop.time() < ends:
            text, count, last, run = await _in_thread(slots, _look, path, run_id, since, fields)
            if count:
                since = int(last)
                yield f"id: {since}\nevent: metrics\ndata: {text}\n\n"
            yield f"event: run\ndata: {json.dumps(run)}\n\n"
            if await request.is_disconnected():
                return
            if count == EVENTS_BATCH:
                continue  # more to replay: the next message as soon as this one is taken
            if run["status"] not in ACTIVE_STATUSES:
                return
            try:
                await asyncio.wait_for(closing.wait(), EVENTS_POLL)
            except TimeoutError:
                pass
    except runlog.RunNotFound:
        return  # deleted while streaming
    finally:
        release()


@router.get("/export.json")
def export_json(run_id: RunId, database: Database) -> JSONResponse:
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


@router.get(
    "/export.csv",
    responses={
        200: {
            "description": "the rows as CSV",
            "content": {"text/csv": {"schema": {"type": "string"}}},
        }
    },
)
def export_csv(
    run_id: RunId,
    database: Database,
    table: Annotated[str, Query(pattern="^(metrics|evaluations)$")] = "metrics",
) -> StreamingResponse:
    """A run's metrics (or evaluations) as CSV; JSON columns stay JSON text in their cells."""
    runlog.get_run(database, run_id)
    rows = (
        runlog.metrics(database, run_id)
        if table == "metrics"
        else runlog.rows_of(database, "evaluations", run_id)
    )
    columns = list(SCHEMA[table]["columns"])
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {k: json.dumps(v) if isinstance(v, dict | list) else v for k, v in row.items()}
        )
    headers = {"Content-Disposition": f'attachment; filename="run-{run_id}-{table}.csv"'}
    return StreamingResponse(iter([buffer.getvalue()]), media_type="text/csv", headers=headers)
