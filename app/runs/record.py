"""The recorded scene of a run: every step's poses and what the agent was doing.

The worker's :class:`SceneRecorder` takes, after every step, the hand's centre, the block's
pose and length and two flags (``bang``, a new block), and the exploration action and plan
stack *when they change*, into chunks of at most :data:`CHUNK_STEPS` steps.  Each chunk is one
``scene_chunks`` row of the SQLite log (``app/schema.py``): ``poses`` is the zlib-compressed
``(count, FIELDS)`` float32 array, ``focus`` the zlib-compressed JSON list of ``[step,
exploration action, plan stack]`` changes, the first at the chunk's first step, so a chunk is
read alone.  A chunk ends at each log interval, when it is written, and, in a run capped to a
pace, each half second (a live run's record trails it by at most an interval or half a
second; each step is packed once); a resumed run writes new chunks from its checkpoint's
step, and a reader takes the newest chunk that holds a step.

:func:`read_scene` turns steps back into the JSON the dashboard's 3D view plays.
"""

from __future__ import annotations

import json
import time
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import sqlite_utils

CHUNK_STEPS = 1000
"""Steps per chunk (50 s of real time at the paper's 20 steps/s)."""
FIELDS = ("hand_x", "hand_y", "x", "y", "z", "qx", "qy", "qz", "qw", "length", "flags")
"""Columns of a chunk's poses: hand centre, block centre and orientation (xyzw), block length
along x, flags (:data:`BANG` | :data:`NEW_BLOCK`)."""
BANG = 1
"""Flag: the block touches the floor at this step."""
NEW_BLOCK = 2
"""Flag: a new block was placed at this step (a replacement or a reset)."""
WRITE_EVERY = 0.5
"""Seconds of wall time after which :meth:`SceneRecorder.due` says to write (a paced run logs
an interval only every 25 s at real time; its record should trail it by half a second, so the
3D view can follow it live within a second)."""
MAX_READ = 5000
"""Most steps one :func:`read_scene` answers."""
LEVEL = 6
"""zlib's compression level."""


def encode_poses(array: np.ndarray) -> bytes:
    return zlib.compress(np.ascontiguousarray(array, dtype="<f4").tobytes(), LEVEL)


def decode_poses(blob: bytes) -> np.ndarray:
    return np.frombuffer(zlib.decompress(blob), dtype="<f4").reshape(-1, len(FIELDS))


def encode_focus(changes: Sequence[Sequence[Any]]) -> bytes:
    return zlib.compress(json.dumps(changes, separators=(",", ":")).encode("utf-8"), LEVEL)


def decode_focus(blob: bytes) -> list[list[Any]]:
    return json.loads(zlib.decompress(blob).decode("utf-8"))


class SceneRecorder:
    """Records a world and an agent after each step; :meth:`row` is the chunk to log."""

    def __init__(self, run_id: int, chunk_steps: int = CHUNK_STEPS):
        self.run_id = run_id
        self.chunk_steps = chunk_steps
        self._rows: list[tuple] = []
        self._start: int | None = None
        self._count = 0
        self._focus: list[list[Any]] = []
        self._last_focus: tuple[str, tuple[str, ...]] | None = None
        self._focus_key: Any = None
        self._version: int | None = None
        self.last_step: int | None = None
        self._written = time.monotonic()
        self.finished_chunks: list[dict[str, Any]] = []

    def capture(self, step: int, world: Any, agent: Any) -> None:
        """Take the state after ``step`` (once per step; a repeated step is ignored)."""
        if step == self.last_step:
            return
        if (
            self._start is None
            or self._count == self.chunk_steps
            or self.last_step is None
            or step != self.last_step + 1
        ):
            self._new_chunk(step)
        position, orientation = world.block_pose()
        version = world.scene_version
        flags = BANG if world.block_on_floor else 0
        if version != self._version:
            flags |= NEW_BLOCK
            self._version = version
        hand = world.hand_position()
        self._rows.append((*hand, *position, *orientation, world.block_length, flags))
        key = _focus_key(agent)
        if key is None or key != self._focus_key or self._count == 0:
            self._focus_key = key
            focus = (agent.exploration_action, tuple(agent.plan_stack))
            if focus != self._last_focus or self._count == 0:
                self._focus.append([step, focus[0], list(focus[1])])
                self._last_focus = focus
        self._count += 1
        self.last_step = step

    def _new_chunk(self, step: int) -> None:
        if self._start is not None and self._count:
            self.finished_chunks.append(self.row())
        self._start = step
        self._count = 0
        self._rows = []
        self._focus = []

    def row(self) -> dict[str, Any]:
        """The chunk being filled, as a ``scene_chunks`` row."""
        assert self._start is not None
        return {
            "run_id": self.run_id,
            "start": self._start,
            "count": self._count,
            "poses": encode_poses(np.array(self._rows, dtype=np.float32)),
            "focus": encode_focus(self._focus),
        }

    def due(self, now: float | None = None) -> bool:
        """Whether :data:`WRITE_EVERY` seconds have passed since the last :meth:`take_rows`."""
        return (time.monotonic() if now is None else now) >= self._written + WRITE_EVERY

    def take_rows(self) -> list[dict[str, Any]]:
        """The chunks to write now: those completed since the last call, and the one filling,
        which ends here (the next step starts a new one), so each step is packed once."""
        self._written = time.monotonic()
        rows, self.finished_chunks = self.finished_chunks, []
        if self._start is not None and self._count:
            rows.append(self.row())
            self._start = None
        return rows


def _focus_key(agent: Any) -> Any:
    """What the exploration action and plan stack are made from, cheap to compare each step
    (whether it babbles; each call frame's plan, goal and whether it waits); None when the
    agent does not show it, and they are then taken every step."""
    stack = getattr(agent, "stack", None)
    if stack is None or not hasattr(agent, "babble"):
        return None
    try:
        return agent.babble is None, tuple(
            (frame.plan_id, id(frame.goal), frame.waiting) for frame in stack
        )
    except AttributeError:
        return None


# --- reading --------------------------------------------------------------------------------


def scene_range(db: sqlite_utils.Database, run_id: int) -> tuple[int, int] | None:
    """The first and last recorded step of a run, or None when nothing is recorded."""
    first, last = db.execute(
        "select min(start), max(start + count - 1) from scene_chunks where run_id = ?", [run_id]
    ).fetchone()
    return None if first is None else (int(first), int(last))


def _chunks(db: sqlite_utils.Database, run_id: int, start: int, end: int) -> list[tuple]:
    """Chunks holding any step of ``[start, end]``, oldest start first."""
    return db.execute(
        "select start, count, poses, focus from scene_chunks where run_id = ? and start <= ? "
        "and start + count - 1 >= ? order by start",
        [run_id, end, start],
    ).fetchall()


def read_scene(
    db: sqlite_utils.Database, run_id: int, start: int, count: int = CHUNK_STEPS
) -> dict[str, Any]:
    """Steps ``start`` … ``start + count − 1`` of a run's record, as columns of JSON numbers.

    ``steps`` lists the steps found (a step recorded twice, by a run and its resumption, is
    taken from the newer chunk); ``focus`` the changes of the exploration action and plan
    stack, with the one in force at the first step found."""
    count = max(1, min(int(count), MAX_READ))
    end = start + count - 1
    rows: dict[int, np.ndarray] = {}
    focus: list[list[Any]] = []
    for chunk_start, chunk_count, poses, focus_blob in _chunks(db, run_id, start, end):
        array = decode_poses(poses)
        for offset in range(max(0, start - chunk_start), min(chunk_count, end - chunk_start + 1)):
            rows[chunk_start + offset] = array[offset]
        changes = decode_focus(focus_blob)
        focus = [c for c in focus if c[0] < chunk_start] + _focus_within(changes, start, end)
    focus = [c for i, c in enumerate(focus) if i == 0 or c[1:] != focus[i - 1][1:]]
    steps = sorted(rows)
    table = np.array([rows[s] for s in steps], dtype=np.float64).reshape(-1, len(FIELDS))
    columns = {name: _rounded(table[:, i]) for i, name in enumerate(FIELDS)}
    columns["flags"] = [int(v) for v in table[:, FIELDS.index("flags")]]
    return {"run_id": run_id, "start": start, "steps": steps, **columns, "focus": focus}


def _focus_within(changes: list[list[Any]], start: int, end: int) -> list[list[Any]]:
    """The changes inside ``[start, end]``, led by the one in force at ``start``."""
    before = [c for c in changes if c[0] <= start]
    inside = [c for c in changes if start < c[0] <= end]
    return ([[start, *before[-1][1:]]] if before else []) + inside


def _rounded(values: np.ndarray) -> list[float]:
    return [round(float(v), 4) for v in values]
