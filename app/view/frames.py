"""A run's recorded scene, read from the SQLite log for the 3D view (app/runs/record.py).

:class:`RunRecord` reads the record in windows of :data:`WINDOW` steps (the ``scene_chunks``
rows that hold them, decoded once; a step recorded twice, by a run and its resumption, is taken
from the newer chunk) and keeps the :data:`KEEP` nearest windows.  A window that may still grow
(a live run's last) is read again when a step past its end is asked for.  Landmarks come from
the metrics rows (one per log interval): the landmarks in force at a step are those of the last
row at or before it.
"""

from __future__ import annotations

import bisect
import json
from collections import OrderedDict
from typing import Any

import numpy as np
import sqlite_utils

from app.runs.record import FIELDS, decode_focus, decode_poses, scene_range
from app.view.draw import Frame

WINDOW = 1000
"""Steps per read."""
KEEP = 8
"""Windows kept per record."""
FALLBACK_SPEED = 2000.0
"""Steps per second taken as a run's own rate when its metrics have none."""


class _Window:
    def __init__(self, start: int, rows: np.ndarray, present: np.ndarray, focus: list[list]):
        self.start = start
        self.rows = rows
        self.present = present
        self.focus = focus
        self.focus_steps = [change[0] for change in focus]

    def frame(self, step: int) -> Frame | None:
        index = step - self.start
        if not 0 <= index < len(self.present) or not self.present[index]:
            return None
        row = self.rows[index]
        at = bisect.bisect_right(self.focus_steps, step) - 1
        change: list[Any] = self.focus[at] if at >= 0 else [step, "none", []]
        # rounded as GET /api/runs/{id}/scene rounds them, so both say the same numbers
        values: dict[str, Any] = dict(zip(FIELDS, (round(float(v), 4) for v in row), strict=True))
        values["flags"] = int(values["flags"])
        exploration, stack = str(change[1]), tuple(str(item) for item in change[2])
        return Frame(step=step, exploration=exploration, stack=stack, **values)


class RunRecord:
    """One run's record, read through ``db`` (a connection owned by the caller's thread)."""

    def __init__(self, db: sqlite_utils.Database, run_id: int):
        self.db = db
        self.run_id = run_id
        self.first: int | None = None
        self.last: int | None = None
        self._windows: OrderedDict[int, _Window] = OrderedDict()
        self._landmark_steps: list[int] = []
        self._landmarks: list[dict[str, list[float]]] = []
        self._speeds: list[float | None] = []
        self.refresh()

    def refresh(self) -> tuple[int, int] | None:
        """Read the first and last recorded step again (a live run's record grows)."""
        span = scene_range(self.db, self.run_id)
        self.first, self.last = span if span is not None else (None, None)
        return span

    def frame(self, step: int) -> Frame | None:
        """The recorded step ``step`` (None when it is not recorded)."""
        start = step - step % WINDOW
        window = self._windows.get(start)
        if window is None or (window.frame(step) is None and self._may_grow(start)):
            window = self._read(start)
        else:
            self._windows.move_to_end(start)
        return window.frame(step)

    def nearest(self, step: int) -> Frame | None:
        """The recorded step closest to ``step`` within the record (clamped to it)."""
        if self.first is None or self.last is None:
            return None
        step = max(self.first, min(self.last, int(step)))
        frame = self.frame(step)
        if frame is None:  # a gap (a resumed run's record): the window's nearest recorded step
            window = self._windows[step - step % WINDOW]
            found = np.flatnonzero(window.present)
            if not len(found):
                return None
            index = int(found[np.argmin(np.abs(found - (step - window.start)))])
            frame = window.frame(window.start + index)
        return frame

    def _may_grow(self, start: int) -> bool:
        return self.last is None or start + WINDOW - 1 >= self.last

    def _read(self, start: int) -> _Window:
        end = start + WINDOW - 1
        rows = np.zeros((WINDOW, len(FIELDS)), dtype=np.float32)
        present = np.zeros(WINDOW, dtype=bool)
        focus: list[list[Any]] = []
        chunks = self.db.execute(
            "select start, count, poses, focus from scene_chunks where run_id = ? and start <= ? "
            "and start + count - 1 >= ? order by start, rowid",
            [self.run_id, end, start],
        ).fetchall()
        for chunk_start, count, poses, focus_blob in chunks:
            array = decode_poses(poses)
            low, high = max(start, chunk_start), min(end, chunk_start + count - 1)
            rows[low - start : high - start + 1] = array[low - chunk_start : high - chunk_start + 1]
            present[low - start : high - start + 1] = True
            changes = decode_focus(focus_blob)
            focus = [c for c in focus if c[0] < chunk_start] + changes
        focus.sort(key=lambda change: change[0])
        window = _Window(start, rows, present, focus)
        self._windows[start] = window
        self._windows.move_to_end(start)
        while len(self._windows) > KEEP:
            self._windows.popitem(last=False)
        return window

    # --- landmarks ---------------------------------------------------------------------------

    def landmarks(self, step: int) -> dict[str, list[float]]:
        """The agent's landmarks in force at ``step`` (read on, for a live run, as it logs)."""
        if not self._landmark_steps or step > self._landmark_steps[-1]:
            self._read_landmarks()
        at = bisect.bisect_right(self._landmark_steps, step) - 1
        return self._landmarks[at] if at >= 0 else {}

    def speed(self, step: int) -> float:
        """The run's own steps per second at ``step`` (its metrics row there; 2 000 when the
        run logged none)."""
        self.landmarks(step)
        at = max(0, bisect.bisect_left(self._landmark_steps, step))
        known = [s for s in self._speeds[at:] if s] or [s for s in self._speeds if s]
        return float(known[0]) if known else FALLBACK_SPEED

    def _read_landmarks(self) -> None:
        since = self._landmark_steps[-1] if self._landmark_steps else -1
        for step, text, speed in self.db.execute(
            "select step, landmarks, steps_per_second from metrics where run_id = ? and step > ? "
            "order by step",
            [self.run_id, since],
        ).fetchall():
            self._landmark_steps.append(int(step))
            self._landmarks.append(_landmark_values(text))
            self._speeds.append(float(speed) if speed else None)


def _landmark_values(text: str | None) -> dict[str, list[float]]:
    try:
        value = json.loads(text) if text else {}
    except ValueError:
        return {}
    return {
        str(name): [float(v) for v in values if isinstance(v, int | float)]
        for name, values in (value.items() if isinstance(value, dict) else [])
        if isinstance(values, list)
    }
