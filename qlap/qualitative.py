"""Qualitative variables and their quantity spaces (§1; paper §II-A, Table I).

A quantity space with landmarks ``L1 < … < Ln`` has ``2n+1`` values, indexed ``0..2n``:
even indices are the open intervals ``(−∞,L1), (L1,L2), …, (Ln,+∞)``, odd indices the
landmarks themselves.  Four kinds of qualitative variable are made from a world's variables:
magnitude (``h_x``), direction of change (``h_x'``), motor (``u_x``) and nominal (``bang``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from qlap.params import Params

QualitativeKind = Literal["magnitude", "direction", "motor", "nominal"]

MAGNITUDE: QualitativeKind = "magnitude"
DIRECTION: QualitativeKind = "direction"
MOTOR: QualitativeKind = "motor"
NOMINAL: QualitativeKind = "nominal"

INFINITY = math.inf

# Direction of change has the single intrinsic landmark 0: values −, 0, + (Table I).
DIRECTION_NEGATIVE = 0
DIRECTION_ZERO = 1
DIRECTION_POSITIVE = 2


class LandmarkError(ValueError):
    """A landmark cannot be added (duplicate, not finite, or the variable learns none)."""


def direction_name(name: str) -> str:
    """The qualitative name of the direction of change of ``name`` (docs/design.md)."""
    return f"{name}'"


def interval_index(landmarks: Sequence[float], x: float, tolerance: float) -> int:
    """The quantity-space index of reading ``x`` (§1).

    A reading within ``tolerance`` of a landmark is at that landmark (an odd index);
    otherwise it is in the interval around it (an even index).
    """
    position = bisect.bisect_left(landmarks, x)
    if position < len(landmarks) and landmarks[position] - x <= tolerance:
        return 2 * position + 1
    if position > 0 and x - landmarks[position - 1] <= tolerance:
        return 2 * position - 1
    return 2 * position


def interval_indices(landmarks: Sequence[float], xs: np.ndarray, tolerance: float) -> np.ndarray:
    """:func:`interval_index` of many readings at once."""
    marks = np.asarray(landmarks, dtype=float)
    position = np.searchsorted(marks, xs, side="left")
    index = 2 * position
    if len(marks):
        above = marks[np.minimum(position, len(marks) - 1)]
        at_above = (position < len(marks)) & (above - xs <= tolerance)
        below = marks[np.maximum(position - 1, 0)]
        at_below = (position > 0) & (xs - below <= tolerance)
        index = np.where(at_above, 2 * position + 1, np.where(at_below, 2 * position - 1, index))
    return index


def value_bounds(landmarks: Sequence[float], index: int) -> tuple[float, float]:
    """The bounds ``(low, high)`` of value ``index``: an interval, or a point low == high."""
    assert 0 <= index <= 2 * len(landmarks), f"index {index} outside the quantity space"
    if index % 2 == 1:
        point = landmarks[index // 2]
        return point, point
    j = index // 2
    low = landmarks[j - 1] if j > 0 else -INFINITY
    high = landmarks[j] if j < len(landmarks) else INFINITY
    return low, high


def index_of_bounds(landmarks: Sequence[float], low: float, high: float) -> int | None:
    """The index whose bounds are exactly ``(low, high)``, or None if no value has them.

    None is how an event on a split interval learns that it no longer exists (§5).
    """
    if low == high:
        position = bisect.bisect_left(landmarks, low)
        if position < len(landmarks) and landmarks[position] == low:
            return 2 * position + 1
        return None
    j = 0 if low == -INFINITY else bisect.bisect_left(landmarks, low) + 1
    if j > 0 and (j - 1 >= len(landmarks) or landmarks[j - 1] != low):
        return None
    expected_high = landmarks[j] if j < len(landmarks) else INFINITY
    return 2 * j if expected_high == high else None


def coarse_indices(landmarks: Sequence[float], cuts: Sequence[float]) -> np.ndarray:
    """For each value index of a quantity space with ``landmarks``, its index in the coarser
    quantity space of ``cuts`` (a subset of the landmarks): a landmark that is a cut stays a
    point, any other value falls in the interval of the cuts around it (§4,
    ``own_context_cuts``)."""
    marks = list(landmarks)
    kept = sorted(float(c) for c in cuts)
    found = np.zeros(2 * len(marks) + 1, dtype=np.int64)
    for index in range(len(found)):
        low, high = value_bounds(marks, index)
        if low == high:
            position = bisect.bisect_left(kept, low)
            at = position < len(kept) and kept[position] == low
            found[index] = 2 * position + 1 if at else 2 * position
        else:  # an interval: below every cut above its low end
            found[index] = 2 * bisect.bisect_right(kept, low) if low != -INFINITY else 0
    return found


@dataclass
class QualitativeVariable:
    """One qualitative variable: its kind, quantity space and the world variable it reads.

    ``source`` is the world's variable name (``h_x`` for both ``h_x`` and ``h_x'``).
    ``low``/``high`` bound the readings (for a motor, the command range).  For a nominal
    variable, ``codes`` are its values and the landmarks are unused.
    """

    name: str
    kind: QualitativeKind
    source: str
    low: float
    high: float
    landmarks: list[float] = field(default_factory=list)
    codes: tuple[float, ...] = ()
    tolerance: float = 0.0
    deadband: float = 0.0

    @property
    def learns_landmarks(self) -> bool:
        """Magnitude and motor variables learn landmarks; the others never do (Table I)."""
        return self.kind in (MAGNITUDE, MOTOR)

    @property
    def size(self) -> int:
        """The number of qualitative values."""
        if self.kind == NOMINAL:
            return len(self.codes)
        return 2 * len(self.landmarks) + 1

    def index(self, x: float) -> int:
        """The value index of a magnitude or motor reading (or nominal code)."""
        if self.kind == NOMINAL:
            return self.codes.index(min(self.codes, key=lambda c: abs(c - x)))
        return interval_index(self.landmarks, x, self.tolerance)

    def indices(self, xs: np.ndarray) -> np.ndarray:
        """:meth:`index` of many magnitude or motor readings (or nominal codes) at once."""
        assert self.kind != DIRECTION, "a direction's values come from changes: direction_indices"
        if self.kind == NOMINAL:
            codes = np.array(self.codes, dtype=float)
            return np.argmin(np.abs(np.asarray(xs, dtype=float)[:, None] - codes[None, :]), axis=1)
        return interval_indices(self.landmarks, xs, self.tolerance)

    def direction_index(self, change: float) -> int:
        """The direction-of-change value of a change per step, with its dead-band (§1)."""
        if abs(change) <= self.deadband:
            return DIRECTION_ZERO
        return DIRECTION_POSITIVE if change > 0 else DIRECTION_NEGATIVE

    def direction_indices(self, changes: np.ndarray) -> np.ndarray:
        """:meth:`direction_index` of many changes at once."""
        changes = np.asarray(changes, dtype=float)
        sign = np.where(changes > 0, DIRECTION_POSITIVE, DIRECTION_NEGATIVE)
        return np.where(np.abs(changes) <= self.deadband, DIRECTION_ZERO, sign)

    def bounds(self, index: int) -> tuple[float, float]:
        """The bounds of value ``index`` (a nominal value is the point of its code)."""
        if self.kind == NOMINAL:
            code = self.codes[index]
            return code, code
        return value_bounds(self.landmarks, index)

    def index_of(self, low: float, high: float) -> int | None:
        """The value with bounds ``(low, high)``, or None when it no longer exists."""
        if self.kind == NOMINAL:
            return self.codes.index(low) if low == high and low in self.codes else None
        return index_of_bounds(self.landmarks, low, high)

    def add_landmark(self, value: float) -> int:
        """Insert landmark ``value``; return the index of the interval it split (§5).

        The split interval ``2j`` becomes ``2j, 2j+1, 2j+2``; every value above shifts by
        two.  No two old values merge.
        """
        if not self.learns_landmarks:
            raise LandmarkError(f"{self.name} is a {self.kind} variable and learns no landmarks")
        if not math.isfinite(value):
            raise LandmarkError(f"landmark {value!r} on {self.name} is not finite")
        if value in self.landmarks:
            raise LandmarkError(f"{self.name} already has the landmark {value!r}")
        position = bisect.bisect_left(self.landmarks, value)
        self.landmarks.insert(position, float(value))
        return 2 * position

    def to_json(self) -> dict:
        """A JSON-ready description (landmarks as exact floats)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "source": self.source,
            "low": _json_number(self.low),
            "high": _json_number(self.high),
            "landmarks": list(self.landmarks),
            "codes": list(self.codes),
            "tolerance": self.tolerance,
            "deadband": self.deadband,
        }

    @classmethod
    def from_json(cls, data: dict) -> QualitativeVariable:
        """Rebuild from :meth:`to_json`."""
        values = dict(data)
        values["low"], values["high"] = float(values["low"]), float(values["high"])
        values["landmarks"] = [float(x) for x in values["landmarks"]]
        values["codes"] = tuple(float(x) for x in values["codes"])
        return cls(**values)


def _json_number(x: float) -> float | str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def qualitative_variables(spec, params: Params) -> list[QualitativeVariable]:
    """The qualitative variables made from one world variable (§1, Table I).

    A continuous sensor gives a magnitude (no landmarks) and a direction of change
    ({0}); a motor gives a motor variable ({0}); a nominal sensor gives one nominal.
    """
    low, high = float(spec.low), float(spec.high)
    if spec.kind == "motor":
        return [QualitativeVariable(spec.name, MOTOR, spec.name, low, high, [0.0])]
    if spec.kind == "nominal":
        codes = tuple(float(c) for c in spec.values) or (low, high)
        return [QualitativeVariable(spec.name, NOMINAL, spec.name, low, high, codes=codes)]
    if spec.kind != "continuous":
        raise ValueError(f"variable {spec.name!r} has unknown kind {spec.kind!r}")
    tolerance = params.landmark_tolerance * (high - low)
    magnitude = QualitativeVariable(spec.name, MAGNITUDE, spec.name, low, high, [], (), tolerance)
    direction = QualitativeVariable(
        direction_name(spec.name),
        DIRECTION,
        spec.name,
        -INFINITY,
        INFINITY,
        [0.0],
        deadband=params.deadband(spec.name),
    )
    return [magnitude, direction]
