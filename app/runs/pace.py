"""Watch pace: a cap on a live run's steps per second, changeable while it runs.

The cap is the run row's ``pace`` column (steps per second; empty or 0: as fast as it goes),
set by ``POST /api/runs/{id}/pace``.  The worker's :class:`Pacer` reads it from the log at most
every :data:`READ_EVERY` seconds and sleeps between steps to hold the rate: 20 steps/s is the
paper's real time (one step is 0.05 s of simulated time).
"""

from __future__ import annotations

import time
from collections.abc import Callable

REAL_TIME = 20.0
"""Steps per second of the paper's real time."""
READ_EVERY = 0.5
"""Seconds between looks at the run's pace in the log."""
MAX_PACE = 1_000_000.0


def check_pace(pace: float | None) -> float | None:
    """``pace`` as stored: None (unlimited) or a rate in (0, :data:`MAX_PACE`]."""
    if pace is None or pace == 0:
        return None
    if not 0 < pace <= MAX_PACE:
        raise ValueError(f"pace must be between 0 and {MAX_PACE:g} steps per second, not {pace}")
    return float(pace)


class Pacer:
    """Sleeps in :meth:`wait` so steps come at most ``read()`` a second (None: no cap)."""

    def __init__(self, read: Callable[[], float | None], clock=time.monotonic, sleep=time.sleep):
        self._read = read
        self._clock = clock
        self._sleep = sleep
        self.pace: float | None = None
        self._next_read = 0.0
        self._next_step: float | None = None

    def wait(self) -> None:
        """Call once per step, before it."""
        now = self._clock()
        if now >= self._next_read:
            self._next_read = now + READ_EVERY
            pace = self._read()
            if pace != self.pace:
                self.pace = pace
                self._next_step = None
        if self.pace is None:
            return
        if self._next_step is not None and now < self._next_step:
            self._sleep(self._next_step - now)
            now = self._next_step
        self._next_step = now + 1.0 / self.pace
