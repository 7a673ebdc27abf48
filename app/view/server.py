"""The one viser server of the ``qlap serve`` process (docs/dashboard.md, *The 3D view*).

:class:`SceneView` starts a :class:`viser.ViserServer` on a free loopback port the first time a
browser asks for the view (so an app that never shows it starts none), adds the fixed bodies of
the scene to the server's shared scene and gives every client that connects its own
:class:`app.view.timeline.Timeline`.  Browsers never reach that port: the app serves viser's
client and proxies its websocket (:mod:`app.api.view`), adding the run (and step) to open to
the upstream URL's path (``/5`` or ``/5/23000``), which the timeline reads back.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
from pathlib import Path

import viser

from app.runs.scene_geometry import geometry
from app.view.draw import add_fixed
from app.view.timeline import Timeline

CLIENT_HTML = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"
"""viser's built client: one self-contained page."""
LOOPBACK = "127.0.0.1"
LOG = logging.getLogger("qlap.view")


def loopback_server() -> viser.ViserServer:
    """A viser server on a free loopback port, without its banner: that port is internal
    (browsers come through the app's own), so printing it would only mislead."""
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=LOOPBACK, port=0, verbose=False)


def stop_quietly(server: viser.ViserServer) -> None:
    """Stop ``server`` without its "Server stopped" line."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def parse_target(path: str) -> tuple[int | None, int | None]:
    """``/5`` → run 5; ``/5/23000`` → run 5 at step 23 000; anything else → neither."""
    parts = [p for p in path.split("?", 1)[0].split("/") if p]
    if not parts or len(parts) > 2 or not all(p.isascii() and p.isdigit() for p in parts):
        return None, None
    run = int(parts[0]) or None
    step = int(parts[1]) if run is not None and len(parts) == 2 else None
    return run, step


class SceneView:
    """The view's viser server and its clients' timelines."""

    def __init__(self, db_path: str | Path):
        self.db_path = str(db_path)
        self._server: viser.ViserServer | None = None
        self._lock = threading.Lock()
        self.timelines: dict[int, Timeline] = {}

    @property
    def started(self) -> bool:
        return self._server is not None

    def port(self) -> int:
        """The loopback port of the viser server, started on first use."""
        with self._lock:
            if self._server is None:
                self._server = self._start()
            return int(self._server.get_port())

    def _start(self) -> viser.ViserServer:
        server = loopback_server()
        shape = geometry()
        add_fixed(server.scene, shape)

        @server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            run, step = parse_target(_request_path(server, client))
            self.timelines[client.client_id] = Timeline(
                client,
                self.db_path,
                shape,
                run_id=run,
                step=step,
                on_close=lambda timeline: self._forget(client.client_id),
            )

        @server.on_client_disconnect
        def _(client: viser.ClientHandle) -> None:
            timeline = self.timelines.pop(client.client_id, None)
            if timeline is not None:
                timeline.close()

        return server

    def _forget(self, client_id: int) -> None:
        """A tab's timeline closed itself: it is no longer one of :attr:`timelines`."""
        self.timelines.pop(client_id, None)

    def stop(self) -> None:
        with self._lock:
            server, self._server = self._server, None
        for timeline in list(self.timelines.values()):
            timeline.close()
        if server is not None:
            stop_quietly(server)


def _request_path(server: viser.ViserServer, client: viser.ClientHandle) -> str:
    """The path the proxy connected with (viser keeps each live connection; its handshake
    request holds the path).  Empty when this viser version keeps it elsewhere."""
    try:
        connection = server._websock_server._live_connections[client.client_id]
        return str(getattr(connection.request, "path"))  # noqa: B009 (None has no path either)
    except (AttributeError, KeyError):
        LOG.warning("viser's connection has no request path: the view opens the newest run")
        return ""
