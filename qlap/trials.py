"""Trials of DBNs: "while the cause persists, then k steps" (docs/algorithm.md §2; paper §II-C).

A *trial* starts at each occurrence of ``X→x`` and ends in success when ``Y→y`` happens while
``X→x`` still holds or within ``k`` steps after it stops holding, capped at ``max_wait``.
:class:`Trials` holds the open trials of every DBN, indexed by the variable whose change ends
them, so a step touches only the trials its events can resolve.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from qlap.dbn import ContextValue


class Trial:
    """One occurrence of a DBN's antecedent, waiting for its consequent (§2, §4)."""

    __slots__ = (
        "id",
        "dbn",
        "start",
        "deadline",
        "cap",
        "holding",
        "context",
        "values",
        "continuous",
        "antecedent_variable",
        "consequent",
    )

    def __init__(
        self,
        id: int,
        dbn: int,
        start: int,
        cap: int,
        antecedent_variable: str,
        consequent: int,
        context: ContextValue,
        values: np.ndarray,
        continuous: np.ndarray,
    ) -> None:
        self.id = id
        self.dbn = dbn
        self.start = start
        self.cap = cap
        self.deadline = cap
        self.holding = True
        self.antecedent_variable = antecedent_variable
        self.consequent = consequent
        self.context = context
        self.values = values
        self.continuous = continuous


class Trials:
    """The open trials of every DBN, indexed so a step touches only what its events concern.

    A trial succeeds when its consequent happens after its start and by its deadline.  The
    deadline is ``start + max_wait`` while the antecedent holds, and becomes
    ``min(start + max_wait, last step it held + k)`` when the antecedent's variable changes.
    """

    def __init__(self, window: int, max_wait: int) -> None:
        self.window = window
        self.max_wait = max_wait
        self.open: dict[int, Trial] = {}
        self._by_consequent: dict[int, dict[int, Trial]] = {}
        self._by_variable: dict[str, dict[int, Trial]] = {}
        self._deadlines: dict[int, list[int]] = {}
        self.next_id = 0

    def start(
        self,
        dbn: int,
        t: int,
        antecedent_variable: str,
        consequent: int,
        context: ContextValue,
        values: np.ndarray,
        continuous: np.ndarray,
    ) -> None:
        """Open a trial of DBN ``dbn`` whose antecedent happened at ``t``."""
        trial = Trial(
            self.next_id,
            dbn,
            t,
            t + self.max_wait,
            antecedent_variable,
            consequent,
            context,
            values,
            continuous,
        )
        self.next_id += 1
        self._index(trial)

    def _index(self, trial: Trial) -> None:
        self.open[trial.id] = trial
        self._by_consequent.setdefault(trial.consequent, {})[trial.id] = trial
        if trial.holding:
            self._by_variable.setdefault(trial.antecedent_variable, {})[trial.id] = trial
        self._deadlines.setdefault(trial.deadline, []).append(trial.id)

    def step(
        self,
        t: int,
        events: Sequence[int],
        changed: Sequence[str],
        cause_ends: Collection[str] = (),
    ) -> list[tuple[Trial, bool]]:
        """Advance to step ``t``; return the trials resolved at ``t`` with their outcome.

        A trial whose antecedent's variable is in ``cause_ends`` and changed at ``t`` does not
        take a consequent of step ``t``: that event is the cause ending, not its effect
        (the change that ends the cause is not its effect, docs/algorithm.md §2)."""
        ended: set[int] = set()
        for variable in changed:
            for trial in self._by_variable.pop(variable, {}).values():
                trial.holding = False
                trial.deadline = min(trial.cap, t - 1 + self.window)
                self._deadlines.setdefault(trial.deadline, []).append(trial.id)
                if variable in cause_ends:
                    ended.add(trial.id)
        resolved: list[tuple[Trial, bool]] = []
        for event in events:
            waiting = self._by_consequent.get(event)
            if waiting:
                for trial in [w for w in waiting.values() if w.start < t and w.id not in ended]:
                    resolved.append((trial, True))
                    self._close(trial)
        for trial_id in sorted(self._deadlines.pop(t, ())):
            due = self.open.get(trial_id)
            if due is not None and due.deadline == t:
                resolved.append((due, False))
                self._close(due)
        return resolved

    def _close(self, trial: Trial) -> None:
        del self.open[trial.id]
        waiting = self._by_consequent.get(trial.consequent)
        if waiting is not None:
            waiting.pop(trial.id, None)
            if not waiting:
                del self._by_consequent[trial.consequent]
        holding = self._by_variable.get(trial.antecedent_variable)
        if holding is not None:
            holding.pop(trial.id, None)

    def drop(self, keep) -> None:
        """Close, without outcome, every open trial for which ``keep(trial)`` is False."""
        for trial in [tr for tr in self.open.values() if not keep(tr)]:
            self._close(trial)

    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """JSON part and arrays of the open trials."""
        trials = sorted(self.open.values(), key=lambda tr: tr.id)
        data = {
            "window": self.window,
            "max_wait": self.max_wait,
            "next_id": self.next_id,
            "trials": [
                [
                    tr.id,
                    tr.dbn,
                    tr.start,
                    tr.cap,
                    tr.deadline,
                    tr.holding,
                    tr.antecedent_variable,
                    tr.consequent,
                    list(tr.context),
                ]
                for tr in trials
            ],
        }
        width = max((len(tr.values) for tr in trials), default=0)
        samples = max((len(tr.continuous) for tr in trials), default=0)
        values = np.zeros((len(trials), width), dtype=np.int64)
        continuous = np.full((len(trials), samples), np.nan)
        for i, tr in enumerate(trials):
            values[i, : len(tr.values)] = tr.values
            continuous[i, : len(tr.continuous)] = tr.continuous
        return data, {"values": values, "continuous": continuous}

    @classmethod
    def from_state(cls, data: dict, arrays: dict[str, np.ndarray]) -> Trials:
        """Rebuild from :meth:`to_state`."""
        trials = cls(int(data["window"]), int(data["max_wait"]))
        trials.next_id = int(data["next_id"])
        for i, row in enumerate(data["trials"]):
            tid, dbn, start, cap, deadline, holding, variable, consequent, context = row
            trial = Trial(
                int(tid),
                int(dbn),
                int(start),
                int(cap),
                str(variable),
                int(consequent),
                tuple(int(c) for c in context),
                np.array(arrays["values"][i], dtype=np.int64),
                np.array(arrays["continuous"][i], dtype=float),
            )
            trial.deadline = int(deadline)
            trial.holding = bool(holding)
            trials._index(trial)
        return trials
