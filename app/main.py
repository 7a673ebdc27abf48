"""The FastAPI app: routers, error handlers, the dashboard's files (docs/design.md).

:func:`create_app` builds the app; its lifespan starts the run manager (which marks runs left
``running`` by a dead process ``interrupted``) and, on the way out, stops every worker.  Named
exceptions become JSON errors: unknown run 404, wrong state 409, a full process budget 429, bad
input 422 with a message naming the field, a log that cannot be written 503 with SQLite's
reason; anything else is a 500 whose body says only that (the traceback goes to the server's
log).  Every request passes :class:`app.api.guard.Guard` first (Host, Origin, JSON bodies, the
1 MB body limit, the token), and every answer carries the security headers of
:mod:`app.api.headers` (no page can frame it).  plotly.js comes from the installed ``plotly``
package, so the dashboard works offline; static files are gzipped.  The dashboard, the API and
the 3D timeline (drawn by the page from the recorded scene) all come through this one app's
port.
"""

from __future__ import annotations

import asyncio
import importlib
import logging
import sqlite3
import sysconfig
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.gzip import GZipMiddleware
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp

from app.api.guard import Guard
from app.api.headers import SecurityHeaders
from app.db import RunNotFound, UnknownColumns
from app.diagnostics.pairs import UnknownEventError
from app.runs.loop import RunConfigError
from app.runs.manager import (
    DatabaseUnwritable,
    RunLimitReached,
    RunManager,
    RunNotActive,
    RunNotOwned,
    RunNotResumable,
    RunOfStudy,
    RunStillActive,
)
from app.settings import Settings


def static_dir() -> Path:
    """The dashboard's files: ``static/`` at the top of a checkout (or an editable install);
    from a wheel, the copy it installs under the environment's data folder
    (``share/qlap/static``, pyproject.toml's data-files)."""
    checkout = Path(__file__).resolve().parents[1] / "static"
    if (checkout / "index.html").is_file() and (checkout / "dashboard.js").is_file():
        return checkout
    return Path(sysconfig.get_paths()["data"]) / "share" / "qlap" / "static"


STATIC_DIR = static_dir()
GZIP_MIN_BYTES = 1000
GZIP_LEVEL = 5
PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"
ROUTERS = (
    "app.api.runs",
    "app.api.metrics",
    "app.api.structure",
    "app.api.studies",
    "app.api.scene",
    "app.api.view",
)
ERROR_STATUS = {
    RunNotFound: 404,
    RunNotActive: 409,
    RunNotOwned: 409,
    RunStillActive: 409,
    RunNotResumable: 409,
    RunOfStudy: 409,
    RunLimitReached: 429,
    RunConfigError: 422,
    UnknownColumns: 422,
    UnknownEventError: 422,
    DatabaseUnwritable: 503,
}
LOG = logging.getLogger("qlap.api")


class _App(FastAPI):
    """The app with its security headers outermost, outside even Starlette's error middleware:
    refusals and 500s carry them too."""

    def build_middleware_stack(self) -> ASGIApp:
        return SecurityHeaders(super().build_middleware_stack())


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (default: from the environment)."""
    settings = settings or Settings.from_env()
    app = _App(title="QLAP", summary="Watch a developing agent learn, live.", lifespan=_lifespan)
    app.state.settings = settings
    for module_name in ROUTERS:
        _include(app, module_name)
    for error_type, code in ERROR_STATUS.items():
        app.add_exception_handler(error_type, _named_error(code))
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(sqlite3.Error, _database_error)
    app.add_exception_handler(Exception, _server_error)
    # gzip (plotly.min.js: 4.8 MB → 1.5 MB in 0.12 s at level 5; level 9 saves 1 % for twice the
    # time); Starlette leaves event streams uncompressed
    app.add_middleware(GZipMiddleware, minimum_size=GZIP_MIN_BYTES, compresslevel=GZIP_LEVEL)
    app.add_middleware(Guard, settings=settings)
    _serve_files(app)
    _health(app)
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
        view = getattr(app.state, "scene_view", None)
        if view is not None:
            await asyncio.to_thread(view.stop)
        await asyncio.to_thread(app.state.manager.shutdown)


def _include(app: FastAPI, module_name: str) -> None:
    app.include_router(importlib.import_module(module_name).router)


def _named_error(code: int):
    async def handler(request: Request, error: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(error)}, status_code=code)

    return handler


async def _validation_error(request: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, RequestValidationError)
    problems = error.errors()
    message = "; ".join(f"{_field(p)}: {p['msg']}" for p in problems)
    detail = [{k: v for k, v in p.items() if k in ("loc", "msg", "type")} for p in problems]
    return JSONResponse({"detail": detail, "message": message}, status_code=422)


async def _database_error(request: Request, error: Exception) -> JSONResponse:
    """A write the routers did themselves (a study's row) that failed: 503 with the reason."""
    LOG.warning("%s %s: the log failed: %s", request.method, request.url.path, error)
    manager = getattr(request.app.state, "manager", None)
    if manager is not None:
        manager.write_error = str(error)
    return JSONResponse({"detail": f"the run log cannot be used now: {error}"}, status_code=503)


async def _server_error(request: Request, error: Exception) -> JSONResponse:
    """A bug: logged with its traceback; the answer names no file, path or line."""
    LOG.error("%s %s failed", request.method, request.url.path, exc_info=error)
    return JSONResponse({"detail": "internal server error (logged by the server)"}, status_code=500)


def _field(problem: dict) -> str:
    """``("body", "steps")`` → ``steps``; the body itself (not an object, bad JSON) → ``body``."""
    if problem.get("type") == "json_invalid":
        return "body"
    return ".".join(str(part) for part in problem["loc"] if part != "body") or "body"


def _health(app: FastAPI) -> None:
    @app.get("/api/health", tags=["health"])
    def health(request: Request) -> dict:
        """Whether the run log can be written (``writable``; else ``reason``), the processes in
        use of the budget, and the open live-update streams."""
        manager: RunManager = request.app.state.manager
        manager.check_writable()
        slots = getattr(request.app.state, "stream_slots", None)
        return {
            "writable": manager.write_error is None,
            "reason": manager.write_error,
            "processes": manager.budget_used(),
            "max_processes": manager.settings.max_runs,
            "streams": slots.open if slots is not None else 0,
            "max_streams": manager.settings.max_streams,
        }


def _serve_files(app: FastAPI) -> None:
    @app.get("/static/plotly.min.js", include_in_schema=False)
    def plotly_js() -> FileResponse:
        return FileResponse(PLOTLY_JS, media_type="text/javascript")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon() -> FileResponse:
        return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml")

    if STATIC_DIR.is_dir():
        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
