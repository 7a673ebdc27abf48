"""The live 3D view of a run's world, hosted by its worker (docs/design.md).

A viser server bound to 127.0.0.1 on a free port (read back with ``get_port()``: viser moves
to another port when one is busy) mirrors the world's bodies.  The worker calls
:meth:`View.update` every step; it returns at once unless a frame is due, so the view sends at
most ``fps`` frames a second of wall time and never slows learning.  Colours show the state:
the block turns yellow while ``bang`` holds, the hand is green while a plan runs and grey while it
babbles.  A text panel shows the step, the exploration action and the plan stack.  The share
button is hidden: the page works offline.

Rotations: PyBullet's are ``xyzw``, viser's ``wxyz``; :func:`wxyz_from_xyzw` converts, here only.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import viser

BANG_COLOUR = (250, 200, 20)
PLAN_COLOUR = (40, 170, 80)
BABBLE_COLOUR = (140, 140, 150)
TEXT_EVERY = 0.5
"""Seconds between updates of the text panel (it changes far less often than poses)."""


def wxyz_from_xyzw(orientation_xyzw: Sequence[float]) -> tuple[float, float, float, float]:
    """Convert a PyBullet quaternion (x, y, z, w) to viser's (w, x, y, z)."""
    x, y, z, w = orientation_xyzw
    return (float(w), float(x), float(y), float(z))


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return int(probe.getsockname()[1])


def _scene_version(world: Any) -> int:
    """Counts changes of the scene's bodies (a replaced block has a new length)."""
    return int(getattr(world, "scene_version", getattr(world, "blocks_replaced", 0)))


def _rgb(rgba: Sequence[float]) -> tuple[int, int, int]:
    scale = 255 if max(rgba[:3]) <= 1.0 else 1
    return tuple(int(round(c * scale)) for c in rgba[:3])  # type: ignore[return-value]


class View:
    """The viser mirror of one world; call :meth:`update` from the worker's loop."""

    def __init__(self, world: Any, fps: float = 30.0, host: str = "127.0.0.1"):
        self.server = viser.ViserServer(host=host, port=free_port(host), verbose=False)
        self.port = int(self.server.get_port())
        self.host = host
        self.period = 1.0 / fps
        self.frames = 0
        self._next_frame = 0.0
        self._next_text = 0.0
        self._scene_version = _scene_version(world)
        self._handles: dict[str, Any] = {}
        self._colours: dict[str, tuple[int, int, int]] = {}
        self.server.gui.configure_theme(show_share_button=False)
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = (0.0, -7.5, 13.0)
        self.server.initial_camera.look_at = (0.0, 2.0, 7.0)
        self._text = self.server.gui.add_markdown("starting …")
        self._build(world)

    @property
    def url(self) -> str:
        """Where a browser finds this view."""
        return f"http://{self.host}:{self.port}"

    def _build(self, world: Any) -> None:
        for handle in self._handles.values():
            handle.remove()
        self._handles.clear()
        self._poses: dict[str, tuple[tuple, tuple]] = {}
        for body in world.scene():
            colour = _rgb(body.rgba)
            self._colours[body.name] = colour
            self._handles[body.name] = self.server.scene.add_box(
                f"/world/{body.name}",
                color=colour,
                dimensions=tuple(map(float, body.size)),
                position=tuple(map(float, body.position)),
                wxyz=wxyz_from_xyzw(body.orientation_xyzw),
            )

    def due(self, now: float | None = None) -> bool:
        """Whether a frame may be sent now (at most ``fps`` a second)."""
        return (time.monotonic() if now is None else now) >= self._next_frame

    def update(
        self,
        world: Any,
        reading: Mapping[str, float] | None = None,
        focus: Mapping[str, Any] | None = None,
    ) -> bool:
        """Send a frame if one is due: poses, colours, and (less often) the text panel."""
        now = time.monotonic()
        if now < self._next_frame:
            return False
        self._next_frame = now + self.period
        version = _scene_version(world)
        if version != self._scene_version:
            self._scene_version = version
            self._build(world)
        moves = [(name, pose) for name, pose in world.poses().items() if self._moved(name, pose)]
        colours = self._colours_now(reading or {}, focus or {})
        if moves or colours:  # each send wakes viser's thread, which costs the loop time
            with self.server.atomic():
                for name, pose in moves:
                    self._move(name, pose)
                for name, colour in colours:
                    self._handles[name].color = colour
        if now >= self._next_text and focus is not None:
            self._next_text = now + TEXT_EVERY
            self._text.content = focus_text(focus)
        self.frames += 1
        return True

    def _moved(self, name: str, pose: tuple[Sequence[float], Sequence[float]]) -> bool:
        return name in self._handles and self._poses.get(name) != (tuple(pose[0]), tuple(pose[1]))

    def _move(self, name: str, pose: tuple[Sequence[float], Sequence[float]]) -> None:
        """Send the parts of a body's pose that changed."""
        handle = self._handles[name]
        position, orientation = tuple(pose[0]), tuple(pose[1])
        previous = self._poses.get(name)
        self._poses[name] = (position, orientation)
        if previous is None or previous[0] != position:
            handle.position = np.asarray(position, dtype=float)
        if previous is None or previous[1] != orientation:
            handle.wxyz = wxyz_from_xyzw(orientation)

    def _colours_now(
        self, reading: Mapping[str, float], focus: Mapping[str, Any]
    ) -> list[tuple[str, tuple[int, int, int]]]:
        """The bodies whose colour must change: block on ``bang``, hand while a plan runs."""
        wanted = {}
        if "block" in self._handles:
            bang = reading.get("bang", 0.0) >= 0.5
            wanted["block"] = BANG_COLOUR if bang else self._colours["block"]
        if "hand" in self._handles:
            wanted["hand"] = PLAN_COLOUR if focus.get("plan_stack") else BABBLE_COLOUR
        return [
            (name, colour)
            for name, colour in wanted.items()
            if tuple(self._handles[name].color) != colour
        ]

    def close(self) -> None:
        """Stop the viser server (safe twice)."""
        if self.server is not None:
            self.server.stop()
            self.server = None  # type: ignore[assignment]


def _exploring(action: str | None) -> str:
    return "motor babble" if action in (None, "babble", "none") else action


def focus_text(focus: Mapping[str, Any]) -> str:
    """Markdown for the text panel: step, exploration action, plan stack."""
    stack = [str(item) for item in focus.get("plan_stack") or []]
    lines = [
        f"**step** {focus.get('step', 0):,}",
        f"**exploring** {_exploring(focus.get('exploration_action'))}",
        "**plan stack** " + (" → ".join(stack) if stack else "(empty: babbling)"),
    ]
    return "\n\n".join(lines)
