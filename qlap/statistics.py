"""Pair statistics for finding new DBNs, over "soon" windows (§2–3; paper §II-C).

For every event type ``E``: ``n(E)`` (occurrences whose window has closed) and the number
of steps ``t`` with ``soon(t, E)`` (``E`` happens in ``(t, t+k]``).  For every ordered pair on
different variables: ``n(E1 ∧ soon E2)``.  An occurrence of ``E1`` at ``t`` is resolved at
``t+k``.  All updates touch only the events of the step and the occurrences still inside
their window, so a step with no events costs nothing per pair.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

NEVER = -(10**18)


@dataclass(frozen=True)
class PairCandidate:
    """A pair ``E1 ⇒ E2`` with its counts and probabilities (§3 rules 1–2)."""

    antecedent: int
    consequent: int
    antecedent_count: int
    successes: int
    probability: float
    base_probability: float


class _Occurrence:
    """An occurrence of ``E1`` whose soon-window is still open, and what followed it."""

    __slots__ = ("time", "event", "variable", "followers")

    def __init__(self, time: int, event: int, variable: str) -> None:
        self.time = time
        self.event = event
        self.variable = variable
        self.followers: set[int] = set()


class PairStatistics:
    """Incremental, sparse counts of events and of "E2 soon after E1" (§3).

    ``variable_of(event_id)`` names an event's variable.  Each variable has a start step
    (when it appeared or its statistics last restarted) from which ``P(soon E)`` is counted.
    """

    def __init__(self, window: int, variable_of: Callable[[int], str]) -> None:
        self.window = window
        self.variable_of = variable_of
        self.occurrences: dict[int, int] = {}
        self.soon_steps: dict[int, int] = {}
        self.last_time: dict[int, int] = {}
        self.pairs: dict[tuple[int, int], int] = {}
        # n(E1) at the moment E2's variable restarted, so n(E1 ∧ soon E2) has the right base.
        self.baselines: dict[tuple[str, int], int] = {}
        self.start: dict[str, int] = {}
        self.pending: deque[_Occurrence] = deque()
        self.now = 0

    def add_variable(self, name: str, t: int) -> None:
        """Count ``name``'s events from step ``t`` on (a new or revealed variable)."""
        self.start[name] = t

    def update(self, t: int, events: Iterable[int]) -> None:
        """Account for the events that happened at step ``t`` (steps must increase)."""
        self.now = t
        events = list(events)
        for event in events:
            self._count_soon(t, event)
            for occurrence in self.pending:
                if occurrence.time < t and occurrence.variable != self.variable_of(event):
                    occurrence.followers.add(event)
        for event in events:
            self.pending.append(_Occurrence(t, event, self.variable_of(event)))
        self._resolve(t)

    def _start_of(self, event: int) -> int:
        return self.start.get(self.variable_of(event), 0)

    def _count_soon(self, t: int, event: int) -> None:
        first_new = max(t - self.window, self.last_time.get(event, NEVER), self._start_of(event))
        self.soon_steps[event] = self.soon_steps.get(event, 0) + max(0, t - first_new)
        self.last_time[event] = t

    def _resolve(self, t: int) -> None:
        while self.pending and self.pending[0].time + self.window <= t:
            occurrence = self.pending.popleft()
            e1 = occurrence.event
            self.occurrences[e1] = self.occurrences.get(e1, 0) + 1
            for e2 in occurrence.followers:
                self.pairs[(e1, e2)] = self.pairs.get((e1, e2), 0) + 1

    def count(self, event: int) -> int:
        """``n(E)``: resolved occurrences since its variable's statistics started."""
        return self.occurrences.get(event, 0)

    def antecedent_count(self, e1: int, e2: int) -> int:
        """Occurrences of ``e1`` that count towards the pair ``(e1, e2)``."""
        return self.count(e1) - self.baselines.get((self.variable_of(e2), e1), 0)

    def base_probability(self, event: int) -> float:
        """``P(soon E)``: the fraction of counted steps with ``E`` in their window."""
        steps = self.now - self._start_of(event) + 1
        if steps <= 0:
            return 0.0
        return min(1.0, self.soon_steps.get(event, 0) / steps)

    def candidates(self) -> list[PairCandidate]:
        """Every pair seen at least once, in id order, with its counts (§3); cost ∝ pairs seen."""
        found = []
        for (e1, e2), successes in sorted(self.pairs.items()):
            trials = self.antecedent_count(e1, e2)
            if trials <= 0:
                continue
            probability = successes / trials
            found.append(
                PairCandidate(e1, e2, trials, successes, probability, self.base_probability(e2))
            )
        return found

    def restart_variable(self, name: str, t: int) -> None:
        """Forget every statistic involving ``name``: it gained a landmark at ``t`` (§5)."""
        on_variable = {
            e
            for e in self.occurrences.keys() | self.last_time.keys()
            if self.variable_of(e) == name
        }
        self.pairs = {
            pair: n
            for pair, n in self.pairs.items()
            if self.variable_of(pair[0]) != name and self.variable_of(pair[1]) != name
        }
        for event in on_variable:
            self.occurrences.pop(event, None)
            self.soon_steps.pop(event, None)
            self.last_time.pop(event, None)
        self.baselines = {
            key: n
            for key, n in self.baselines.items()
            if key[0] != name and self.variable_of(key[1]) != name
        }
        for event, n in self.occurrences.items():
            self.baselines[(name, event)] = n
        self.pending = deque(o for o in self.pending if o.variable != name)
        for occurrence in self.pending:
            occurrence.followers = {e for e in occurrence.followers if self.variable_of(e) != name}
        self.start[name] = t + 1

    def to_state(self) -> dict:
        """JSON-ready state (keys flattened to lists)."""
        return {
            "window": self.window,
            "now": self.now,
            "occurrences": sorted(self.occurrences.items()),
            "soon_steps": sorted(self.soon_steps.items()),
            "last_time": sorted(self.last_time.items()),
            "pairs": [[a, b, n] for (a, b), n in sorted(self.pairs.items())],
            "baselines": [[v, e, n] for (v, e), n in sorted(self.baselines.items())],
            "start": sorted(self.start.items()),
            "pending": [[o.time, o.event, o.variable, sorted(o.followers)] for o in self.pending],
        }

    @classmethod
    def from_state(cls, data: dict, variable_of: Callable[[int], str]) -> PairStatistics:
        """Rebuild from :meth:`to_state`."""
        stats = cls(int(data["window"]), variable_of)
        stats.now = int(data["now"])
        stats.occurrences = {int(e): int(n) for e, n in data["occurrences"]}
        stats.soon_steps = {int(e): int(n) for e, n in data["soon_steps"]}
        stats.last_time = {int(e): int(n) for e, n in data["last_time"]}
        stats.pairs = {(int(a), int(b)): int(n) for a, b, n in data["pairs"]}
        stats.baselines = {(str(v), int(e)): int(n) for v, e, n in data["baselines"]}
        stats.start = {str(v): int(n) for v, n in data["start"]}
        for time, event, variable, followers in data["pending"]:
            occurrence = _Occurrence(int(time), int(event), str(variable))
            occurrence.followers = {int(f) for f in followers}
            stats.pending.append(occurrence)
        return stats
