"""A new DBN's first trials, replayed from the history buffer (``Params.replay_history``).

QLAP.md §4 gathers a DBN's statistics from the step it is created.  Its pair (§3) was found
on the occurrences before that, and the ring buffer of §5.2 still holds them: replaying the
antecedent's occurrences in the buffer through the same "while the cause persists" rule
(§2; ``dbn.Trials``) gives the DBN the trials it would have had, had it existed over the
buffer, under the current landmarks.  A rare effect seen mostly during motor babbling (the
hand pushing the block) then keeps those trials instead of starting from the few that come
once the agent practises its own actions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qlap.dbn import DBN
from qlap.qualitative import DIRECTION


@dataclass(frozen=True)
class Replay:
    """Every variable's value index at every step held in the history (one table a learning
    step, shared by the DBNs created in it)."""

    values: np.ndarray  # [row, column of Model.order] value index
    known: np.ndarray  # [row, column] whether the value was observed
    continuous: np.ndarray  # [row, Model.learnable] readings

    @classmethod
    def of(cls, model) -> Replay:
        """The table of ``model``'s history under its current landmarks."""
        history = model.history
        _, rows = history.chronological()
        aux = history.aux_rows()
        n = len(rows)
        readings: dict[str, np.ndarray] = {}
        for j, name in enumerate(history.columns):
            readings[name] = rows[:, j]
        for j, name in enumerate(history.aux_columns):
            readings[name] = aux[:, j]
        missing = np.full(n, np.nan)
        values = np.zeros((n, len(model.order)), dtype=np.int64)
        known = np.zeros((n, len(model.order)), dtype=bool)
        for name in model.order:
            variable = model.variables[name]
            x = readings.get(variable.source, missing)
            column = model.column[name]
            if variable.kind == DIRECTION:
                change = np.diff(x, prepend=np.nan)
                ok = ~np.isnan(change)
                index = variable.direction_indices(np.nan_to_num(change))
            else:
                ok = ~np.isnan(x)
                index = variable.indices(np.nan_to_num(x))
            values[:, column] = np.where(ok, index, 0)
            known[:, column] = ok
        continuous = np.stack(
            [readings.get(model.variables[name].source, missing) for name in model.learnable],
            axis=1,
        ) if model.learnable else np.zeros((n, 0))
        return cls(values, known, continuous)

    def holds(self, model, event) -> np.ndarray | None:
        """Per row, whether ``event``'s value held (None: the value no longer exists)."""
        variable = model.variables.get(event.variable)
        target = None if variable is None else variable.index_of(event.low, event.high)
        if target is None:
            return None
        column = model.column[event.variable]
        return (self.values[:, column] == target) & self.known[:, column]

    def onsets(self, model, event) -> np.ndarray:
        """Rows at which ``event`` happened (its value starts to hold after a known value)."""
        holds = self.holds(model, event)
        if holds is None or len(holds) < 2:
            return np.zeros(0, dtype=np.int64)
        known = self.known[:, model.column[event.variable]]
        before = np.concatenate([[True], holds[:-1] | ~known[:-1]])
        return np.flatnonzero(holds & ~before)

    def seed(self, model, dbn: DBN) -> int:
        """Record in ``dbn`` the trials its antecedent's occurrences in the history resolved
        to; returns how many.  ``dbn`` must be new (empty context)."""
        p = model.params
        starts = self.onsets(model, dbn.antecedent)
        effects = self.onsets(model, dbn.consequent)
        if len(starts) == 0:
            return 0
        n = len(self.values)
        holds = self.holds(model, dbn.antecedent)
        ends = np.flatnonzero(holds[:-1] & ~holds[1:])  # last row of each run of holds
        cause_end_counts = p.count_cause_end_effects or dbn.antecedent.variable in model.motors
        recorded = 0
        for s in starts:
            k = np.searchsorted(ends, s)
            end = int(ends[k]) if k < len(ends) else None  # None: still holding at the end
            cap = s + p.max_wait
            if end is None:
                deadline = cap
            else:
                deadline = min(cap, end + p.soon_window)
            j = np.searchsorted(effects, s, side="right")
            success = False
            while j < len(effects) and effects[j] <= deadline:
                if cause_end_counts or end is None or effects[j] != end + 1:
                    success = True
                    break
                j += 1
            if not success and deadline > n - 1:
                continue  # not resolved by now: it would still be open
            dbn.record((), self.values[s].copy(), self.continuous[s].copy(), success)
            recorded += 1
        return recorded
