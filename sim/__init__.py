"""The PyBullet table-top world (docs/design.md; paper Section IV-A).

Knows nothing of QLAP.  Importing ``sim`` registers the Gymnasium id ``qlap/TableTop-v0``.
"""

from __future__ import annotations

import gymnasium

from sim.bodies import Body
from sim.env import EPISODE_STEPS, TableTopEnv
from sim.variables import MOTOR_NAMES, VARIABLE_NAMES, VARIABLES, UnknownVariableError, Variable
from sim.world import World, WorldClosedError, WorldNotResetError

ENV_ID = "qlap/TableTop-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID, entry_point="sim.env:TableTopEnv", max_episode_steps=EPISODE_STEPS
    )

__all__ = [
    "ENV_ID",
    "MOTOR_NAMES",
    "VARIABLES",
    "VARIABLE_NAMES",
    "Body",
    "TableTopEnv",
    "UnknownVariableError",
    "Variable",
    "World",
    "WorldClosedError",
    "WorldNotResetError",
]
