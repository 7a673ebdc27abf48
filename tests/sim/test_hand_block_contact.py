"""Pushing the block: the contact effects QLAP must find (docs/design.md, the world; Fig. 2)."""

from __future__ import annotations

import pytest


def _crossing(readings, name: str, upwards: bool) -> int:
    """Index of the first reading at which ``name`` crosses 0 (within contact slop of 0.01)."""
    for i in range(1, len(readings)):
        before, after = readings[i - 1][name], readings[i][name]
        if upwards and before < 0.0 <= after + 0.01:
            return i
        if not upwards and before > 0.0 >= after - 0.01:
            return i
    raise AssertionError(f"{name} never crossed 0 {'upwards' if upwards else 'downwards'}")


@pytest.mark.parametrize(
    ("side", "u_x", "u_y", "relation", "upwards", "edge"),
    [
        ("left", 1.0, 0.0, "x_rl", True, "e_r"),
        ("right", -1.0, 0.0, "x_lr", False, "e_l"),
        ("near", 0.0, 1.0, "y_tb", True, "e_t"),
    ],
)
def test_contact_then_the_block_moves_towards_the_edge(
    driver, side, u_x, u_y, relation, upwards, edge
) -> None:
    driver.approach(side)
    start = len(driver.readings)
    before = driver.command(0.0, 0.0, 1)
    driver.command(u_x, u_y, 12)
    readings = driver.readings[start:]
    contact = _crossing(readings, relation, upwards)
    # Before contact the block stands still; after it, the edge distance falls every step.
    assert all(r[edge] == pytest.approx(before[edge], abs=1e-3) for r in readings[: contact - 1])
    after = [r[edge] for r in readings[contact : contact + 5]]
    assert all(b < a - 0.2 for a, b in zip(after, after[1:], strict=False))
    # While pushing, the hand stays at the block's side: the relation stays about 0.
    assert all(abs(r[relation]) < 0.05 for r in readings[contact : contact + 5])


def test_the_block_stays_put_when_the_hand_passes_by(driver) -> None:
    driver.to_near_lane()
    before = driver.command(0.0, 0.0, 1)
    driver.go_to(-6.0, -1.5)
    driver.go_to(6.0, -1.5)
    after = driver.readings[-1]
    assert (after["e_l"], after["e_r"], after["e_t"]) == pytest.approx(
        (before["e_l"], before["e_r"], before["e_t"]), abs=1e-3
    )


def test_a_hit_block_slides_on_then_stops_without_turning(driver) -> None:
    driver.approach("left")
    driver.command(1.0, 0.0, 6)
    moving = driver.command(0.0, 0.0, 1)
    rest = driver.command(0.0, 0.0, 40)
    assert 1.2 < moving["e_r"] - rest["e_r"] < 2.2  # friction 0.06: it slides on about 2 units
    assert driver.command(0.0, 0.0, 1)["e_r"] == pytest.approx(rest["e_r"], abs=1e-4)
    _, (x, y, z, w) = driver.world.block_pose()
    assert abs(z) < 1e-6  # no turn about the vertical


def test_block_moved_steps_count_the_pushes_not_the_passes(driver) -> None:
    world = driver.world
    driver.to_near_lane()
    start = world.block_moved_steps
    driver.go_to(-6.0, -1.5)
    driver.go_to(6.0, -1.5)
    assert world.block_moved_steps == start  # the hand passed by
    driver.approach("left")
    touched = world.block_moved_steps
    driver.command(1.0, 0.0, 6)
    driver.command(0.0, 0.0, 20)
    assert touched == start  # approaching stops short of the block
    assert world.block_moved_steps - touched == 19  # 6 pushing steps, 13 sliding on
