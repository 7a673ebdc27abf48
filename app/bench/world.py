"""World steps per second with random motors.

Measures the whole :meth:`sim.world.World.step` (motor parsing, physics, readings, block life
cycle) in this process, and, for comparison, the bare physics of the same commands on the same
scene (one motor call and ``stepSimulation`` a step), so the world's own cost is the difference.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from itertools import islice

import numpy as np
import pybullet as p

from sim.bodies import HAND_JOINTS
from sim.dimensions import DEFAULT_SUBSTEPS, HAND_MAX_FORCE, HAND_MAX_SPEED
from sim.random_motors import random_motors
from sim.world import World


@dataclass(frozen=True)
class WorldBenchmark:
    """One measurement: steps, wall seconds, rates, and the blocks that fell meanwhile."""

    steps: int
    substeps: int
    seconds: float
    steps_per_second: float
    physics_steps_per_second: float
    python_microseconds_per_step: float
    blocks_replaced: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _physics_only_rate(world: World, commands: list[tuple[float, float]]) -> float:
    """Rate of the same commands sent straight to the joints: one motor call and one
    ``stepSimulation`` a step, no readings, no block life cycle (joint limits hold the hand)."""
    client = world._require_ready()
    hand = world._hand
    start = time.perf_counter()
    for u_x, u_y in commands:
        p.setJointMotorControlArray(
            hand,
            HAND_JOINTS,
            p.VELOCITY_CONTROL,
            targetVelocities=[HAND_MAX_SPEED * u_x, HAND_MAX_SPEED * u_y],
            forces=[HAND_MAX_FORCE] * 2,
            physicsClientId=client,
        )
        p.stepSimulation(physicsClientId=client)
    return len(commands) / (time.perf_counter() - start)


def measure_world(
    steps: int = 20_000, seed: int = 0, substeps: int = DEFAULT_SUBSTEPS
) -> WorldBenchmark:
    """Step a fresh world ``steps`` times with held random motors and time it."""
    if steps < 1:
        raise ValueError(f"steps must be at least 1; got {steps}")
    rng = np.random.default_rng(seed)
    with World(seed=seed, substeps=substeps) as world:
        world.reset()
        commands = list(islice(random_motors(rng), steps))
        start = time.perf_counter()
        for command in commands:
            world.step(command)
        seconds = time.perf_counter() - start
        replaced = world.blocks_replaced
        world.reset(seed=seed)
        physics = _physics_only_rate(world, commands)
    rate = steps / seconds
    return WorldBenchmark(
        steps=steps,
        substeps=substeps,
        seconds=seconds,
        steps_per_second=rate,
        physics_steps_per_second=physics,
        python_microseconds_per_step=1e6 * (1 / rate - 1 / physics),
        blocks_replaced=replaced,
    )
