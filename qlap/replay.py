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

from dataclasses import dataclass, field

import numpy as np

from qlap.contexts import reliability
from qlap.dbn import DBN
from qlap.qualitative import DIRECTION


@dataclass(frozen=True)
class Replay:
    """Every variable's value index at every step held in the history (one table a learning
    step, shared by the DBNs created in it)."""

    values: np.ndarray  # [row, column of Model.order] value index
    known: np.ndarray  # [row, column] whether the value was observed
    fresh: np.ndarray  # [row, column] the reading is a new object's: no event there
    continuous: np.ndarray  # [row, Model.learnable] readings
    # event -> cumulative count of its onsets (index i: onsets in rows < i), built once
    _onset_sums: dict = field(default_factory=dict, compare=False, repr=False)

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
        fresh = np.zeros((n, len(model.order)), dtype=bool)
        replaced = history.replaced_rows()
        for name in model.order:
            variable = model.variables[name]
            x = readings.get(variable.source, missing)
            column = model.column[name]
            if variable.source in model._replaceable:
                fresh[:, column] = replaced
            if variable.kind == DIRECTION:
                change = np.diff(x, prepend=np.nan)
                ok = ~np.isnan(change) & ~fresh[:, column]
                index = variable.direction_indices(np.nan_to_num(change))
            else:
                ok = ~np.isnan(x)
                index = variable.indices(np.nan_to_num(x))
            values[:, column] = np.where(ok, index, 0)
            known[:, column] = ok
        continuous = (
            np.stack(
                [readings.get(model.variables[name].source, missing) for name in model.learnable],
                axis=1,
            )
            if model.learnable
            else np.zeros((n, 0))
        )
        return cls(values, known, fresh, continuous)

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
        column = model.column[event.variable]
        known = self.known[:, column]
        before = np.concatenate([[True], holds[:-1] | ~known[:-1]])
        return np.flatnonzero(holds & ~before & ~self.fresh[:, column])

    def longest_run(self, model, name: str, index: int) -> int:
        """The most steps in a row, over the history, that variable ``name`` held the value
        ``index`` (``Params.persistent_contexts``)."""
        column = model.column.get(name)
        if column is None:
            return 0
        held = (self.values[:, column] == index) & self.known[:, column]
        if not held.any():
            return 0
        edges = np.flatnonzero(np.diff(np.concatenate([[0], held.astype(np.int8), [0]])))
        return int((edges[1::2] - edges[0::2]).max())

    def spontaneous_rate(
        self, model, dbn: DBN, value: tuple[int, ...], window: int
    ) -> tuple[float, int]:
        """How often ``dbn``'s consequent follows soon in context value ``value`` without its
        antecedent, over the history: ``(n(soon E2) + 1) / (n + 2)`` over the ``n`` rows with
        that value and no E1 within ``window`` steps either side (Laplace, as rel is, so a
        value seldom seen without its cause reads near 1/2), and ``n``
        (``Params.min_plan_lift``)."""
        rows = np.ones(len(self.values), dtype=bool)
        for name, index in zip(dbn.context, value, strict=True):
            column = model.column.get(name)
            if column is None:
                return float(reliability(0, 0)), 0
            rows &= (self.values[:, column] == index) & self.known[:, column]
        quiet, soon = self._quiet(model, dbn, window)
        rows &= quiet
        steps = int(rows.sum())
        return float(reliability(int(soon[rows].sum()), steps)), steps

    def spontaneous_counts(
        self, model, dbn: DBN, name: str, window: int, n_values: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`spontaneous_rate`'s counts for each value index of variable ``name`` alone
        (the DBN's context aside): per value, the rows with no E1 within ``window`` steps either
        side after which E2 came soon, and those rows (``Params.causal_contexts``)."""
        column = model.column[name]
        quiet, soon = self._quiet(model, dbn, window)
        rows = quiet & self.known[:, column]
        values = np.minimum(self.values[rows, column], n_values - 1)
        steps = np.bincount(values, minlength=n_values)[:n_values]
        soon_steps = np.bincount(values, weights=soon[rows], minlength=n_values)[:n_values]
        return soon_steps.astype(np.int64), steps

    def _quiet(self, model, dbn: DBN, window: int) -> tuple[np.ndarray, np.ndarray]:
        """Per row: no E1 within ``window`` steps either side; E2 within the next ``window``."""
        n = len(self.values)
        t = np.arange(n)
        last = np.minimum(t + window, n - 1) + 1
        causes = self._onset_sum(model, dbn.antecedent)
        effects = self._onset_sum(model, dbn.consequent)
        quiet = causes[last] == causes[np.maximum(t - window, 0)]  # no E1 in [t - k, t + k]
        soon = effects[last] > effects[t + 1]  # E2 in (t, t + k]
        return quiet, soon

    def _onset_sum(self, model, event) -> np.ndarray:
        """``sums[i]``: onsets of ``event`` in rows ``< i`` (computed once per event)."""
        sums = self._onset_sums.get(event)
        if sums is None:
            marks = np.zeros(len(self.values) + 1, dtype=np.int64)
            marks[1:][self.onsets(model, event)] = 1
            sums = self._onset_sums[event] = np.cumsum(marks)
        return sums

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
        # each start's run of holds ends at the first end at or after it (none: still holding)
        k = np.searchsorted(ends, starts)
        has_end = k < len(ends)
        end = ends[np.minimum(k, len(ends) - 1)] if len(ends) else np.zeros_like(starts)
        cap = starts + p.max_wait
        deadline = np.where(has_end, np.minimum(cap, end + p.soon_window), cap)
        # the first effect after the start; the cause's own ending (end + 1) does not count
        # unless asked, and effects are onsets, so at most that one is skipped
        beyond = n + p.max_wait + 1
        padded = np.concatenate([effects, [beyond, beyond]])
        j = np.searchsorted(effects, starts, side="right")
        first = padded[j]
        if not cause_end_counts:
            skip = has_end & (first == end + 1)
            first = np.where(skip, padded[j + 1], first)
        success = first <= deadline
        resolved = success | (deadline <= n - 1)  # the others would still be open
        rows = starts[resolved]
        dbn.record_many((), self.values[rows], self.continuous[rows], success[resolved])
        recorded = len(rows)
        return recorded
