"""Events ``A→a`` and their identity (§2; paper §II-B).

``A→a`` happens at step ``t`` when ``A(t−1) ≠ a`` and ``A(t) = a``.  An event is named by
its variable and the bounds of the value (landmark values), not by the value's index, so
its identity survives new landmarks elsewhere in the quantity space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _number(x: float) -> str:
    if x == math.inf:
        return "+∞"
    if x == -math.inf:
        return "−∞"
    return f"{x:.4g}"


@dataclass(frozen=True, order=True)
class Event:
    """``variable → value``: the value is the interval ``(low, high)`` or the point low == high."""

    variable: str
    low: float
    high: float

    @property
    def is_point(self) -> bool:
        """True for a landmark or nominal value, False for an open interval."""
        return self.low == self.high

    def __str__(self) -> str:
        if self.variable.endswith("'"):
            sign = {(-math.inf, 0.0): "−", (0.0, 0.0): "0", (0.0, math.inf): "+"}
            mark = sign.get((self.low, self.high))
            if mark is not None:
                return f"{self.variable}→{mark}"
        if self.is_point:
            return f"{self.variable}→{_number(self.low)}"
        return f"{self.variable}→({_number(self.low)}, {_number(self.high)})"

    def to_json(self) -> list:
        """``[variable, low, high]`` with infinities as the strings ``"-inf"``/``"inf"``.

        Strict JSON has no infinity; ``float("inf")`` reads the strings back.
        """
        return [self.variable, _json_number(self.low), _json_number(self.high)]

    @classmethod
    def from_json(cls, data: list) -> Event:
        """Rebuild from :meth:`to_json`."""
        variable, low, high = data
        return cls(str(variable), float(low), float(high))


def _json_number(x: float) -> float | str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


class EventTable:
    """Interns events as small integer ids, so statistics can key on ints (§3).

    Ids are never reused: an event on a split interval keeps its id, it just stops
    happening.
    """

    def __init__(self) -> None:
        self.events: list[Event] = []
        self._ids: dict[Event, int] = {}

    def id(self, event: Event) -> int:
        """The id of ``event``, interning it on first sight."""
        found = self._ids.get(event)
        if found is None:
            found = len(self.events)
            self._ids[event] = found
            self.events.append(event)
        return found

    def find(self, event: Event) -> int | None:
        """The id of ``event`` if it was ever seen."""
        return self._ids.get(event)

    def __getitem__(self, event_id: int) -> Event:
        return self.events[event_id]

    def __len__(self) -> int:
        return len(self.events)

    def to_json(self) -> list:
        """The interned events in id order."""
        return [event.to_json() for event in self.events]

    @classmethod
    def from_json(cls, data: list) -> EventTable:
        """Rebuild from :meth:`to_json` (ids preserved)."""
        table = cls()
        for item in data:
            table.id(Event.from_json(item))
        return table
