"""The history buffer: the last ``history_steps`` steps of readings and events
(docs/algorithm.md §5).

Event landmarks (qlap/landmarks.py) and the persistence of context values (qlap/replay.py)
read it; its memory is bounded by its length.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np


class History:
    """Ring buffer of the last ``length`` steps of magnitude readings and events (§5.2).

    Memory is bounded: ``length × columns`` floats and the events of ``length`` steps.
    """

    def __init__(
        self, length: int, columns: Sequence[str], aux_columns: Sequence[str] = ()
    ) -> None:
        self.length = length
        self.columns = list(columns)
        self.values = np.full((length, len(self.columns)), np.nan)
        # the other readings (motor commands, nominal sensors), for replaying trials
        self.aux_columns = list(aux_columns)
        self.aux = np.full((length, len(self.aux_columns)), np.nan)
        self.babbled = np.ones(length, dtype=bool)
        self.replaced = np.zeros(length, dtype=bool)
        """Per row: its reading is a new object's (``REPLACED``), no continuation of the last."""
        self.written = 0
        self.last_time = -1
        self.events: deque[tuple[int, int]] = deque()
        self._occurrences: tuple[int, dict[int, np.ndarray]] = (-1, {})

    def add_column(self, name: str) -> None:
        """A revealed variable: its past readings are unknown (NaN)."""
        self.columns.append(name)
        self.values = np.hstack([self.values, np.full((self.length, 1), np.nan)])

    def add_aux_column(self, name: str) -> None:
        """A motor or nominal variable: its past readings are unknown (NaN)."""
        self.aux_columns.append(name)
        self.aux = np.hstack([self.aux, np.full((self.length, 1), np.nan)])

    def append(
        self,
        t: int,
        row: Sequence[float],
        events: Sequence[int],
        babbled: bool = True,
        aux: Sequence[float] | None = None,
        replaced: bool = False,
    ) -> None:
        """Record step ``t`` (one call per step, steps increasing); ``babbled``: whether the
        motor commands of step ``t`` were babbled rather than chosen by a plan; ``aux``: the
        readings of :attr:`aux_columns`; ``replaced``: the reading is a new object's."""
        if aux is not None:
            self.aux[self.written % self.length] = aux
        self.values[self.written % self.length] = row
        self.babbled[self.written % self.length] = babbled
        self.replaced[self.written % self.length] = replaced
        self.written += 1
        self.last_time = t
        for event in events:
            self.events.append((t, event))
        oldest = t - min(self.written, self.length) + 1
        while self.events and self.events[0][0] < oldest:
            self.events.popleft()

    def chronological(self) -> tuple[int, np.ndarray]:
        """``(first step, readings in time order)`` of the steps held."""
        held = min(self.written, self.length)
        return self.last_time - held + 1, self._in_order(self.values)

    def aux_rows(self) -> np.ndarray:
        """The :attr:`aux_columns` readings in the order of :meth:`chronological`."""
        return self._in_order(self.aux)

    def babbled_rows(self) -> np.ndarray:
        """Per row of :meth:`chronological`, whether that step's motor commands were babbled."""
        return self._in_order(self.babbled)

    def replaced_rows(self) -> np.ndarray:
        """Per row of :meth:`chronological`, whether its reading is a new object's."""
        return self._in_order(self.replaced)

    def _in_order(self, ring: np.ndarray) -> np.ndarray:
        """The held rows of a ring-buffer array, oldest first."""
        held = min(self.written, self.length)
        if held < self.length:
            return ring[:held]
        split = self.written % self.length
        return np.concatenate([ring[split:], ring[:split]])

    def occurrences(self) -> dict[int, np.ndarray]:
        """Event id → the steps (in the buffer) at which it happened (kept until the next
        step is appended)."""
        if self._occurrences[0] == self.written:
            return self._occurrences[1]
        found: dict[int, list[int]] = {}
        for t, event in self.events:
            found.setdefault(event, []).append(t)
        table = {event: np.array(times) for event, times in found.items()}
        self._occurrences = (self.written, table)
        return table

    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON part and arrays."""
        data = {
            "length": self.length,
            "columns": self.columns,
            "written": self.written,
            "last_time": self.last_time,
            "aux_columns": self.aux_columns,
        }
        events = np.array(list(self.events), dtype=np.int64).reshape(-1, 2)
        arrays = {
            "values": self.values,
            "events": events,
            "babbled": self.babbled,
            "replaced": self.replaced,
        }
        return data, {**arrays, "aux": self.aux}

    @classmethod
    def from_state(cls, data: dict, arrays: dict[str, np.ndarray]) -> History:
        """Rebuild from :meth:`to_state`."""
        history = cls(int(data["length"]), data["columns"], data.get("aux_columns", ()))
        history.values = np.array(arrays["values"], dtype=float)
        if "aux" in arrays:
            history.aux = np.array(arrays["aux"], dtype=float).reshape(
                history.length, len(history.aux_columns)
            )
        if "babbled" in arrays:
            history.babbled = np.array(arrays["babbled"], dtype=bool)
        if "replaced" in arrays:
            history.replaced = np.array(arrays["replaced"], dtype=bool)
        history.written = int(data["written"])
        history.last_time = int(data["last_time"])
        history.events = deque((int(t), int(e)) for t, e in arrays["events"])
        return history
