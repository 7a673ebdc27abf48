"""The FastAPI app: routers, error handlers, the dashboard's files (DESIGN.md, "HTTP API").

:func:`create_app` builds the app; its lifespan starts the run manager (which marks runs left
``running`` by a dead process ``interrupted``) and, on the way out, stops every worker.  Named
exceptions become JSON errors: unknown run 404, wrong state 409, too many runs 429, bad input
422 with a message naming the field.  plotly.js comes from the installed ``plotly`` package, so
the dashboard works offline.
"""

from __future__ import annotations

import asyncio
import importlib
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from app.db import RunNotFound, UnknownColumns
from app.manager import (
    RunLimitReached,
    RunManager,
    RunNotActive,
    RunNotOwned,
    RunStillActive,
)
from app.pairs import UnknownEventError
from app.runloop import RunConfigError
from app.settings import Settings

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
ROUTERS = ("app.api.runs", "app.api.metrics", "app.api.structure", "app.api.studies")
ERROR_STATUS = {
    RunNotFound: 404, RunNotActive: 409, RunNotOwned: 409, RunStillActive: 409,
    RunLimitReached: 429,
    RunConfigError: 422, UnknownColumns: 422, UnknownEventError: 422,
}


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from the environment)."""
    settings = settings or Settings.from_env()
    app = FastAPI(title="QLAP", summary="Watch a developing agent learn, live.",
                  lifespan=_lifespan)
    app.state.settings = settings
    for module_name in ROUTERS:
        _include(app, module_name)
    for error_type, code in ERROR_STATUS.items():
        app.add_exception_handler(error_type, _named_error(code))
    app.add_exception_handler(RequestValidationError, _validation_error)
    _serve_files(app)
    return app


@asynccontextmanager
async def _lifespan(app: FastAPI) -> AsyncIterator[None]:
    app.state.closing = asyncio.Event()
    loop = asyncio.get_running_loop()
    app.state.begin_closing = lambda: loop.call_soon_threadsafe(app.state.closing.set)
    app.state.manager = RunManager(app.state.settings)
    try:
        yield
    finally:
        app.state.closing.set()
        await asyncio.to_thread(app.state.manager.shutdown)


def _include(app: FastAPI, module_name: str) -> None:
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name != module_name:
            raise
        return
    app.include_router(module.router)


def _named_error(code: int):
    async def handler(request: Request, error: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(error)}, status_code=code)

    return handler


async def _validation_error(request: Request, error: RequestValidationError) -> JSONResponse:
    problems = error.errors()
    message = "; ".join(f"{_field(p)}: {p['msg']}" for p in problems)
    detail = [{k: v for k, v in p.items() if k in ("loc", "msg", "type")} for p in problems]
    return JSONResponse({"detail": detail, "message": message}, status_code=422)


def _field(problem: dict) -> str:
    """``("body", "steps")`` → ``steps``; the body itself (not an object, bad JSON) → ``body``."""
    if problem.get("type") == "json_invalid":
        return "body"
    return ".".join(str(part) for part in problem["loc"] if part != "body") or "body"


def _serve_files(app: FastAPI) -> None:
    @app.get("/static/plotly.min.js", include_in_schema=False)
    def plotly_js() -> FileResponse:
        return FileResponse(PLOTLY_JS, media_type="text/javascript")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
