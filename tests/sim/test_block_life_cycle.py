"""Blocks fall off the table, ``bang`` is seen, and a new block appears (paper Section IV-A)."""

from __future__ import annotations

import pybullet as p
import pytest

from sim.geometry import boxes_overlap
from sim.placement import hand_bounds, in_reach

PUSHES = {
    "right": ("left", 1.0, 0.0),
    "left": ("right", -1.0, 0.0),
    "far": ("near", 0.0, 1.0),
}
"""Edge to push the block off: (side the hand pushes from, u_x, u_y)."""


def _assert_new_block_is_placed_well(driver) -> None:
    low, high = driver.block_bounds()
    assert -5.0 <= low[0] and high[0] <= 5.0 and 0.0 <= low[1] and high[1] <= 5.0
    assert low[2] == pytest.approx(7.0, abs=1e-3)
    assert in_reach(low, high)
    hand_low, hand_high = hand_bounds(*driver.world.hand_position())
    assert not boxes_overlap(low, high, hand_low, hand_high)


@pytest.mark.parametrize("edge", ["right", "left", "far"])
def test_pushing_the_block_off_an_edge_bangs_then_replaces_it(driver, edge) -> None:
    side, u_x, u_y = PUSHES[edge]
    world = driver.world
    driver.approach(side)
    old_length = world.block_length
    steps = driver.push_until_bang(u_x, u_y, max_steps=60)
    assert steps <= 60
    bang = driver.readings[-1]
    assert bang["bang"] == 1.0 and bang["z_f"] < 0.05
    assert world.blocks_replaced == 0
    after = driver.command(0.0, 0.0, 1)
    assert after["bang"] == 0.0 and after["z_f"] == pytest.approx(7.0, abs=1e-3)
    assert world.blocks_replaced == 1
    assert world.replacement_reasons == {"fell": 1, "out_of_reach": 0}
    assert world.block_length != old_length
    _assert_new_block_is_placed_well(driver)


def test_bang_is_seen_even_when_hidden_and_the_block_is_still_replaced() -> None:
    from sim.world import World

    from .conftest import Driver  # noqa: TID252 - the fixture module of this folder

    with World(seed=3, hidden=("bang", "z_f")) as world:
        world.reset()
        driver = Driver(world)
        driver.approach("left")
        driver.push_until_bang(1.0, 0.0, max_steps=60)
        assert "bang" not in driver.readings[-1]
        driver.command(0.0, 0.0, 1)
        assert world.replacement_reasons["fell"] == 1


def test_block_lengths_over_many_replacements_lie_in_range_and_vary(driver) -> None:
    world = driver.world
    lengths = [world.block_length]
    for _ in range(12):
        driver.approach("left")
        driver.push_until_bang(1.0, 0.0, max_steps=60)
        driver.command(0.0, 0.0, 1)
        lengths.append(world.block_length)
        _assert_new_block_is_placed_well(driver)
    assert world.blocks_replaced == 12
    assert all(1.0 <= length <= 3.0 for length in lengths)
    assert len({round(length, 6) for length in lengths}) == 13
    assert max(lengths) - min(lengths) > 1.0


def test_a_block_out_of_reach_is_replaced_after_the_grace_steps(driver) -> None:
    world = driver.world
    # A block resting on top of the hand is off the floor but cannot be pushed: out of reach.
    driver.go_to(-6.0, -1.5)
    p.resetBasePositionAndOrientation(
        world._block, (-6.0, -1.5, 8.41), (0.0, 0.0, 0.0, 1.0), physicsClientId=world._client
    )
    for _ in range(20):
        driver.command(0.0, 0.0, 1)
        assert world.blocks_replaced == 0
    driver.command(0.0, 0.0, 1)
    assert world.replacement_reasons == {"fell": 0, "out_of_reach": 1}
