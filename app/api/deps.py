"""Dependencies the routers inject: settings, a read connection per request, the manager."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

import sqlite_utils
from fastapi import Path as FastPath
from fastapi import Query, Request

from app import db as runlog
from app.runs.manager import RunManager
from app.settings import Settings


def get_settings(request: Request) -> Settings:
    """The app's settings."""
    return request.app.state.settings


def get_db(request: Request) -> Iterator[sqlite_utils.Database]:
    """A connection to the log for this request only (the API process only reads)."""
    database = runlog.connect(request.app.state.settings.db_path, readonly=True)
    try:
        yield database
    finally:
        database.close()


def get_manager(request: Request) -> RunManager:
    """The run manager owning this app's workers."""
    return request.app.state.manager


MAX_INT = 2**62
"""Largest integer a path or query takes (SQLite's integers end at 2**63 - 1): beyond, 422."""
RunId = Annotated[int, FastPath(ge=1, le=MAX_INT, description="the run's id")]
Step = Annotated[int, Query(ge=-1, le=MAX_INT, description="only rows with step > since")]


def error_responses() -> dict:
    """The error answers every route may give, declared in the OpenAPI schema (each body is
    :class:`app.api.models.ErrorBody`; a 422's ``detail`` is a string or a list of problems)."""
    from app.api.models import ErrorBody

    words = {
        400: "Host not allowed",
        401: "token missing or wrong",
        403: "cross-origin request refused",
        404: "not found",
        409: "not in a state for this",
        413: "request body over 1 MB",
        415: "request body not JSON",
        422: "bad input, naming the field",
        429: "process budget or stream limit reached",
        503: "the run log cannot be written now",
    }
    return {code: {"model": ErrorBody, "description": text} for code, text in words.items()}
