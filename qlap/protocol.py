"""The small protocol through which QLAP meets any world (docs/design.md).

QLAP knows nothing of PyBullet.  A world describes its variables with objects that have
the attributes of :class:`VariableSpec` (duck-typed: ``sim`` has its own class with the same
fields), hands the agent a reading each step as a mapping ``name -> float`` and takes motor
commands back as a mapping ``motor name -> float``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

VariableKind = Literal["motor", "continuous", "nominal"]

MOTOR: VariableKind = "motor"
CONTINUOUS: VariableKind = "continuous"
NOMINAL: VariableKind = "nominal"


@dataclass(frozen=True)
class VariableSpec:
    """One variable a world exposes: its name, kind and range.

    ``low``/``high`` bound the readings (for a nominal variable, the smallest and largest
    code).  ``values`` lists a nominal variable's codes (``bang``: ``(0.0, 1.0)``).
    """

    name: str
    kind: VariableKind
    low: float
    high: float
    values: tuple[float, ...] = ()
    replaceable: bool = False
    """The reading measures an object the world may replace (the block): on a step whose
    reading carries :data:`REPLACED`, its value changes without an event."""


class VariableLike(Protocol):
    """What QLAP reads of a world's description of a variable: :class:`VariableSpec`'s
    fields (``replaceable`` is read where present)."""

    @property
    def name(self) -> str: ...

    @property
    def kind(self) -> str: ...

    @property
    def low(self) -> float: ...

    @property
    def high(self) -> float: ...

    @property
    def values(self) -> Sequence[float]: ...


REPLACED = "replaced"
"""A reading's key (value 1.0) on the first step of a new object (a reset, a new block): the
``replaceable`` variables' readings belong to it, so their jump is no change of anything."""


Reading = Mapping[str, float]
MotorCommand = Mapping[str, float]


@runtime_checkable
class World(Protocol):
    """What QLAP needs of a world: variables, a reset and a step.

    ``reset`` and ``step`` return the reading of every *visible* variable, motors included
    (a motor's reading is the command in force).  ``reveal`` makes hidden variables visible
    from the next reading on (the transfer condition's second phase).
    """

    @property
    def variables(self) -> Sequence[VariableLike]: ...

    def reset(self, seed: int | None = None) -> Reading: ...

    def step(self, motors: MotorCommand) -> Reading: ...

    def reveal(self, names: Sequence[str]) -> None: ...
