"""The world as a Gymnasium ``Env`` (id ``qlap/TableTop-v0``), so standard RL tools can use it.

Action: a ``Box`` of ``(u_x, u_y)`` in [−1, 1].  Observation: a ``float32`` ``Box`` over the
visible variables in the order of ``env.unwrapped.variable_names`` (``bang`` as 0/1), clipped to
the variables' ranges.  Reward is the paper's evaluation task (Section IV-B): −0.01 a step and
+10 when the block hits the floor, which ends the episode; the registered id adds the paper's
300-step episode limit.  QLAP itself ignores the reward: it is given no task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sim.dimensions import DEFAULT_SUBSTEPS
from sim.world import World

STEP_REWARD = -0.01
SUCCESS_REWARD = 10.0
EPISODE_STEPS = 300


class TableTopEnv(gym.Env):
    """Gymnasium wrapper of :class:`sim.world.World` (paper Section IV)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, hidden: Sequence[str] = (), substeps: int = DEFAULT_SUBSTEPS) -> None:
        self.world = World(hidden=hidden, substeps=substeps)
        self.variable_names = self.world.variable_names
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._low = np.array([v.low for v in self.world.variables], dtype=np.float32)
        self._high = np.array([v.high for v in self.world.variables], dtype=np.float32)
        self.observation_space = gym.spaces.Box(self._low, self._high, dtype=np.float32)

    def _observation(self, reading: dict[str, float]) -> np.ndarray:
        values = np.fromiter((reading[n] for n in self.variable_names), np.float32)
        return np.clip(values, self._low, self._high)

    def _info(self) -> dict[str, Any]:
        return {
            "block_length": self.world.block_length,
            "blocks_replaced": self.world.blocks_replaced,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Place hand and block at random; a seed makes the episode replayable."""
        super().reset(seed=seed)
        if seed is None and not self.world.ready:
            seed = int(self.np_random.integers(2**63))
        reading = self.world.reset(seed=seed)
        return self._observation(reading), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One 0.05 s step; the episode ends (``terminated``) when the block hits the floor."""
        reading = self.world.step(action)
        success = self.world.block_on_floor
        reward = STEP_REWARD + (SUCCESS_REWARD if success else 0.0)
        return self._observation(reading), reward, success, False, self._info()

    def close(self) -> None:
        """Release the physics client (safe twice)."""
        self.world.close()
