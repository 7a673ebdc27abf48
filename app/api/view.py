"""The 3D view through the app's one port: viser's client, its websocket, recordings.

``GET /viser/`` (and ``/viser/{id}/``, ``/viser/{id}/{step}/``) serve viser's built client; the
client derives its websocket's URL from the page's (``/viser``, ``/viser/{id}``, …), which is
proxied here to the loopback viser server of :class:`app.view.server.SceneView`, keeping the
subprotocol (``viser-v<version>``) on both legs.  The websocket passes the same guard as the
API (:mod:`app.api.guard`): an allowed Host, no foreign Origin, and the token when the server
has one; otherwise it is refused before the handshake (HTTP 403).
``GET /api/runs/{id}/export.viser`` is a finished run's recording (:mod:`app.view.export`).
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

import websockets
from fastapi import APIRouter, Depends, Query, WebSocket, WebSocketDisconnect
from fastapi import Path as FastPath
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from starlette.datastructures import Headers
from websockets.typing import Subprotocol

from app import db as runlog
from app.api.deps import MAX_INT, RunId, error_responses, get_settings
from app.api.guard import Guard, _cross_origin, host_name
from app.schema import ACTIVE_STATUSES
from app.settings import Settings
from app.view.export import DEFAULT_EVERY, NothingRecorded, export_viser
from app.view.server import CLIENT_HTML, SceneView

router = APIRouter(tags=["view"])
_CLIENT: dict[str, str] = {}
ViewStep = Annotated[int, FastPath(ge=0, le=MAX_INT, description="the step to open at")]


def scene_view(request_or_socket) -> SceneView:
    """The app's one :class:`SceneView` (made on first use; the lifespan stops it)."""
    state = request_or_socket.app.state
    view = getattr(state, "scene_view", None)
    if view is None:
        view = state.scene_view = SceneView(state.settings.db_path)
    return view


def _client_page() -> HTMLResponse:
    if "html" not in _CLIENT:
        _CLIENT["html"] = CLIENT_HTML.read_text(encoding="utf-8")
    return HTMLResponse(_CLIENT["html"], headers={"Cache-Control": "no-cache"})


@router.get("/viser", include_in_schema=False)
def client_root() -> RedirectResponse:
    return RedirectResponse("/viser/", status_code=307)


@router.get("/viser/", include_in_schema=False)
def client_page() -> HTMLResponse:
    """viser's client; it opens the newest run."""
    return _client_page()


@router.get("/viser/{run_id}/", include_in_schema=False)
def client_page_run(run_id: RunId) -> HTMLResponse:
    """viser's client on run ``run_id`` (its last step, or live)."""
    return _client_page()


@router.get("/viser/{run_id}/{step}/", include_in_schema=False)
def client_page_step(run_id: RunId, step: ViewStep) -> HTMLResponse:
    """viser's client on run ``run_id`` at ``step``."""
    return _client_page()


async def _no_app(scope: Any, receive: Any, send: Any) -> None:
    raise RuntimeError("websocket_refusal uses only the guard's checks")


def websocket_refusal(settings: Settings, headers: Headers, scheme: str) -> str | None:
    """Why the guard refuses this websocket handshake (``scheme`` ``ws`` or ``wss``), or None:
    the API's own checks of Host, Origin (a browser always sends one) and the token."""
    guard = Guard(_no_app, settings)  # its checks only
    if not guard.host_allowed(host_name(headers.get("host", ""))):
        return "this Host is not allowed"
    problem = _cross_origin(headers, "https" if scheme == "wss" else "http")
    if problem:
        return problem
    if not guard.token_ok(headers):
        return "this server needs its token"
    return None


@router.websocket("/viser")
@router.websocket("/viser/{run_id}")
@router.websocket("/viser/{run_id}/{step}")
async def proxy(websocket: WebSocket, run_id: int | None = None, step: int | None = None):
    """viser's websocket, proxied to the loopback viser server (subprotocol kept)."""
    settings: Settings = websocket.app.state.settings
    if websocket_refusal(settings, websocket.headers, websocket.scope.get("scheme", "ws")):
        await websocket.close(code=1008)  # before accept: the handshake is refused (403)
        return
    offered = [
        p.strip()
        for p in websocket.headers.get("sec-websocket-protocol", "").split(",")
        if p.strip()
    ]
    port = await asyncio.to_thread(scene_view(websocket).port)
    target = "".join(f"/{part}" for part in (run_id, step) if part is not None) or "/"
    async with websockets.connect(
        f"ws://127.0.0.1:{port}{target}",
        subprotocols=[Subprotocol(p) for p in offered] or None,
        max_size=None,
        compression=None,
        open_timeout=30,
    ) as upstream:
        await websocket.accept(subprotocol=upstream.subprotocol)
        tasks = [
            asyncio.create_task(_down(upstream, websocket)),
            asyncio.create_task(_up(websocket, upstream)),
        ]
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    try:
        await websocket.close()
    except (RuntimeError, WebSocketDisconnect):  # already closed by the browser
        pass


async def _down(upstream, websocket: WebSocket) -> None:
    async for message in upstream:
        if isinstance(message, bytes):
            await websocket.send_bytes(message)
        else:
            await websocket.send_text(message)


async def _up(websocket: WebSocket, upstream) -> None:
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
        data = message.get("bytes")
        await upstream.send(data if data is not None else message.get("text", ""))


@router.get(
    "/api/runs/{run_id}/export.viser",
    response_class=Response,
    responses={**error_responses(), 200: {"content": {"application/octet-stream": {}}}},
)
async def export(
    run_id: RunId,
    settings: Annotated[Settings, Depends(get_settings)],
    every: Annotated[int, Query(ge=1, le=10_000, description="steps between frames")] = (
        DEFAULT_EVERY
    ),
) -> Response:
    """A finished run's recorded scene as a ``.viser`` recording (a frame every ``every``
    steps, played at real time), for viser's client: ``/viser/?playbackPath=URL``.  409 while
    the run goes or when it recorded nothing."""
    database = runlog.connect(settings.db_path, readonly=True)
    try:
        run = runlog.get_run(database, run_id)
    finally:
        database.close()
    if run["status"] in ACTIVE_STATUSES:
        return JSONResponse(
            {"detail": "the run is still going: export it once it has ended"}, status_code=409
        )
    try:
        data = await asyncio.to_thread(export_viser, settings.db_path, run_id, every)
    except NothingRecorded as error:
        return JSONResponse({"detail": str(error)}, status_code=409)
    return Response(
        data,
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.viser"'},
    )
