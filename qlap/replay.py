"""The history buffer replayed as a table of qualitative values (docs/algorithm.md §6).

The ring buffer of readings (§5) holds raw magnitudes; a :class:`Replay` is every variable's
value index at every buffered step under the *current* landmarks, built once per learning
step.  Plan making reads it to tell whether a context value persists (restriction 2's
persistent contexts): how long, at most, a variable held a value in a row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qlap.qualitative import DIRECTION


@dataclass(frozen=True)
class Replay:
    """Every variable's value index at every step held in the history (one table a learning
    step, shared by the DBNs created in it)."""

    values: np.ndarray  # [row, column of Model.order] value index
    known: np.ndarray  # [row, column] whether the value was observed
    fresh: np.ndarray  # [row, column] the reading is a new object's: no event there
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
        values = np.zeros((n, len(model.order)), dtype=np.int16)
        known = np.zeros((n, len(model.order)), dtype=bool)
        fresh = np.zeros((n, len(model.order)), dtype=bool)
        replaced = history.replaced_rows()
        for name in model.order:
            variable = model.variables[name]
            x = readings.get(variable.source, missing)
            column = model.column[name]
            if variable.source in model.replaceable:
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
