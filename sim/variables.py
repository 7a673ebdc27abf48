"""The world's variables, named exactly as in the paper (Section IV-A, Fig. 2).

``u_x, u_y`` are motors; ``h_x, h_y, x_rl, x_lr, y_tb, z_f, e_l, e_r, e_t`` continuous; ``bang``
nominal (0.0 or 1.0).  With the directions of change of the nine continuous ones that is the
paper's 21 qualitative variables.  A :class:`Variable` has the fields of
``qlap.protocol.VariableSpec`` (``sim`` must not import ``qlap``, so it has its own class).

Ranges bound every reading while the block is on, or falling from, the table: the block is
replaced soon after it leaves the hand's reach (see :mod:`sim.world`), so it never strays far.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from sim.dimensions import BLOCK_HEIGHT, HAND_SIZE, REACH_X, REACH_Y, TABLE_HEIGHT

VariableKind = Literal["motor", "continuous", "nominal"]


@dataclass(frozen=True)
class Variable:
    """One variable of the world: name, kind, range, and a nominal variable's codes."""

    name: str
    kind: VariableKind
    low: float
    high: float
    values: tuple[float, ...] = ()
    replaceable: bool = False
    """Whether the reading measures the block, which the world replaces (so its value may
    jump from one block to the next: no change of the block, see :data:`REPLACED`)."""


REPLACED = "replaced"
"""A key a reading carries (value 1.0) on the first step of a new block: a reset, or a block
replaced after it fell or left the hand's reach.  Its ``replaceable`` variables then read the
new block, so their change from the last reading is no event."""


class UnknownVariableError(ValueError):
    """A name given to ``hidden`` or ``reveal`` is not one of the world's sensor variables."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        super().__init__(
            f"unknown variable {name!r}: the world's sensor variables are {', '.join(valid)}"
        )
        self.name = name


_HALF_HAND = HAND_SIZE / 2
_BLOCK_SPAN_X = (-9.0, 9.0)
"""Where a block's corners can be before it is replaced: within about 4 units of a side edge."""
_BLOCK_SPAN_Y = (-4.0, 9.0)

VARIABLES: tuple[Variable, ...] = (
    Variable("u_x", "motor", -1.0, 1.0),
    Variable("u_y", "motor", -1.0, 1.0),
    Variable("h_x", "continuous", *REACH_X),
    Variable("h_y", "continuous", *REACH_Y),
    Variable(
        "x_rl",
        "continuous",
        REACH_X[0] + _HALF_HAND - _BLOCK_SPAN_X[1],
        REACH_X[1] + _HALF_HAND - _BLOCK_SPAN_X[0],
        replaceable=True,
    ),
    Variable(
        "x_lr",
        "continuous",
        REACH_X[0] - _HALF_HAND - _BLOCK_SPAN_X[1],
        REACH_X[1] - _HALF_HAND - _BLOCK_SPAN_X[0],
        replaceable=True,
    ),
    Variable(
        "y_tb",
        "continuous",
        REACH_Y[0] + _HALF_HAND - _BLOCK_SPAN_Y[1],
        REACH_Y[1] + _HALF_HAND - _BLOCK_SPAN_Y[0],
        replaceable=True,
    ),
    Variable("z_f", "continuous", -0.5, TABLE_HEIGHT + 2 * BLOCK_HEIGHT, replaceable=True),
    Variable("bang", "nominal", 0.0, 1.0, (0.0, 1.0), replaceable=True),
    Variable("e_l", "continuous", _BLOCK_SPAN_X[0] + 5.0, _BLOCK_SPAN_X[1] + 5.0, replaceable=True),
    Variable("e_r", "continuous", 5.0 - _BLOCK_SPAN_X[1], 5.0 - _BLOCK_SPAN_X[0], replaceable=True),
    Variable("e_t", "continuous", 5.0 - _BLOCK_SPAN_Y[1], 5.0 - _BLOCK_SPAN_Y[0], replaceable=True),
)
"""Every variable, in the order of readings and of the Gymnasium observation."""

VARIABLE_NAMES: tuple[str, ...] = tuple(variable.name for variable in VARIABLES)

BLOCK_READINGS: tuple[str, ...] = ("e_l", "e_r", "e_t")
"""The readings only the block's own motion changes (its distances to the table's edges): what
tells that the block was moved (``qlap probe``, the paper's one-stroke evaluation episodes)."""

BLOCK_MOVED = 0.02
"""A step moved the block when one of :data:`BLOCK_READINGS` changed by more than this."""
MOTOR_NAMES: tuple[str, ...] = ("u_x", "u_y")
SENSOR_NAMES: tuple[str, ...] = tuple(n for n in VARIABLE_NAMES if n not in MOTOR_NAMES)


def check_sensor_names(names: Sequence[str]) -> tuple[str, ...]:
    """Return ``names`` as a tuple, or raise :class:`UnknownVariableError` for a non-sensor.

    Only sensors can be hidden: the agent always sets its own motors (§1).
    """
    if isinstance(names, str):
        names = (names,)
    for name in names:
        if name not in SENSOR_NAMES:
            raise UnknownVariableError(name, SENSOR_NAMES)
    return tuple(names)


def visible_variables(hidden: Iterable[str]) -> tuple[Variable, ...]:
    """The variables not in ``hidden``, in the world's order."""
    hidden_set = set(hidden)
    return tuple(variable for variable in VARIABLES if variable.name not in hidden_set)
