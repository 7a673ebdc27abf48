"""Fixtures for the world's tests: a world, and a scripted hand that drives it by its motors."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from sim.dimensions import HAND_SIZE
from sim.geometry import box_extent
from sim.world import World

NEAR_LANE = -1.5
"""A y off the table's near edge, where the hand passes every block."""


class Driver:
    """Moves the hand with motor commands only, recording every reading on the way."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.readings: list[dict[str, float]] = []

    def command(self, u_x: float, u_y: float, steps: int) -> dict[str, float]:
        """Hold ``(u_x, u_y)`` for ``steps`` steps; return the last reading."""
        for _ in range(steps):
            self.readings.append(self.world.step((u_x, u_y)))
        return self.readings[-1]

    def go_to(self, x: float, y: float, max_steps: int = 200) -> None:
        """Steer the hand's centre straight to (x, y) at full speed, slowing for the last step."""
        for _ in range(max_steps):
            h_x, h_y = self.world.hand_position()
            if abs(h_x - x) < 1e-4 and abs(h_y - y) < 1e-4:
                return
            u_x = max(-1.0, min(1.0, (x - h_x) / 0.25))
            u_y = max(-1.0, min(1.0, (y - h_y) / 0.25))
            self.readings.append(self.world.step((u_x, u_y)))
        raise AssertionError(f"hand did not reach {(x, y)}: at {self.world.hand_position()}")

    def block_bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        position, orientation = self.world.block_pose()
        half = (self.world.block_length / 2, 0.5, 0.5)
        return box_extent(position, orientation, half)

    def to_near_lane(self) -> None:
        """Bring the hand to the near lane without touching the block."""
        low, high = self.block_bounds()
        h_x, h_y = self.world.hand_position()
        half = HAND_SIZE / 2
        beside = h_x + half < low[0] - 0.1 or h_x - half > high[0] + 0.1
        if h_y - half > high[1] and not beside:
            # The hand is beyond the block's far side: slide clear of it in x first.
            clear_x = low[0] - 1.0 if low[0] - 1.0 > -6.0 else high[0] + 1.0
            self.go_to(clear_x, h_y)
        self.go_to(self.world.hand_position()[0], NEAR_LANE)

    def approach(self, side: str) -> None:
        """Put the hand 0.6 units off the block's ``left``, ``right`` or ``near`` side."""
        self.to_near_lane()
        low, high = self.block_bounds()
        centre_y = (low[1] + high[1]) / 2
        half = HAND_SIZE / 2
        if side == "left":
            self.go_to(low[0] - half - 0.6, NEAR_LANE)
            self.go_to(low[0] - half - 0.6, centre_y)
        elif side == "right":
            self.go_to(high[0] + half + 0.6, NEAR_LANE)
            self.go_to(high[0] + half + 0.6, centre_y)
        else:
            self.go_to((low[0] + high[0]) / 2, NEAR_LANE)

    def push_until_bang(self, u_x: float, u_y: float, max_steps: int) -> int:
        """Push at ``(u_x, u_y)`` until ``bang``; return the steps taken."""
        for steps in range(1, max_steps + 1):
            self.readings.append(self.world.step((u_x, u_y)))
            if self.world.block_on_floor:
                return steps
        raise AssertionError(f"no bang within {max_steps} steps")


@pytest.fixture
def world() -> Iterator[World]:
    w = World(seed=3)
    w.reset()
    yield w
    w.close()


@pytest.fixture
def driver(world: World) -> Driver:
    return Driver(world)
