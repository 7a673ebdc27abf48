"""Dependencies the routers inject: settings, a read connection per request, the manager."""

from __future__ import annotations

from collections.abc import Iterator

import sqlite_utils
from fastapi import Request

from app import db as runlog
from app.manager import RunManager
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
