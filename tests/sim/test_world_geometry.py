"""Relational variables equal the geometry of the hand's and block's poses (paper Fig. 2)."""

from __future__ import annotations

import itertools

import numpy as np
import pybullet as p
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.geometry import box_extent, relations
from sim.world import World


def _corners(position, orientation_xyzw, size) -> np.ndarray:
    """The box's eight corners in world coordinates, via PyBullet's own rotation matrix."""
    rotation = np.array(p.getMatrixFromQuaternion(orientation_xyzw)).reshape(3, 3)
    signs = np.array(list(itertools.product((-0.5, 0.5), repeat=3)))
    return np.asarray(position) + (signs * np.asarray(size)) @ rotation.T


def _expected(
    hand_x: float, hand_y: float, corners: np.ndarray, upright: np.ndarray | None = None
) -> dict[str, float]:
    """The readings: sides from ``upright`` (the block's corners as if untilted) when given,
    the height above the floor from the lowest of ``corners``."""
    lowest = corners.min(axis=0)[2]
    sides = corners if upright is None else upright
    low, high = sides.min(axis=0), sides.max(axis=0)
    low = (low[0], low[1], lowest)
    return {
        "x_rl": (hand_x + 0.4) - low[0],
        "x_lr": (hand_x - 0.4) - high[0],
        "y_tb": (hand_y + 0.4) - low[1],
        "z_f": low[2],
        "e_l": low[0] - (-5.0),
        "e_r": 5.0 - high[0],
        "e_t": 5.0 - high[1],
    }


def test_relations_of_a_block_turned_a_quarter_turn() -> None:
    quarter = p.getQuaternionFromEuler((0.0, 0.0, np.pi / 2))
    low, high = box_extent((1.0, 2.0, 7.5), quarter, (1.0, 0.5, 0.5))
    values = relations(0.0, 0.0, low, high)
    assert values == pytest.approx((-0.1, -1.9, -0.6, 7.0, 5.5, 3.5, 2.0), abs=1e-9)


def test_readings_equal_the_geometry_of_the_poses_while_babbling() -> None:
    """The block's sides are read from its centre and size (a tipping block's tilted corners
    would seem to move toward both side edges), its height from its lowest corner."""
    rng = np.random.default_rng(11)
    checked = tipped = 0
    with World(seed=5) as world:
        world.reset()
        for step in range(3000):
            if step % 10 == 0:
                motors = rng.uniform(-1.0, 1.0, 2)
            reading = world.step(motors)
            if world.block_on_floor:
                continue
            position, orientation = world.block_pose()
            size = (world.block_length, 1.0, 1.0)
            corners = _corners(position, orientation, size)
            upright = _corners(position, (0.0, 0.0, 0.0, 1.0), size)
            expected = _expected(*world.hand_position(), corners, upright)
            # the sensors resolve 10⁻³ units (SENSOR_DECIMALS): readings are rounded to it
            assert {n: reading[n] for n in expected} == pytest.approx(expected, abs=5.0001e-4)
            assert all(reading[n] == round(reading[n], 3) for n in expected)
            hand = world.hand_position()
            assert (reading["h_x"], reading["h_y"]) == (round(hand[0], 3), round(hand[1], 3))
            checked += 1
            tipped += abs(orientation[3]) < 0.999
        assert world.blocks_replaced >= 1
    assert checked > 2500 and tipped > 0


@given(
    angles=st.tuples(*[st.floats(-np.pi, np.pi)] * 3),
    half=st.tuples(*[st.floats(0.1, 2.0)] * 3),
    centre=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
)
@settings(max_examples=200, deadline=None)
def test_box_extent_is_the_range_of_the_corners(angles, half, centre) -> None:
    orientation = p.getQuaternionFromEuler(angles)
    corners = _corners(centre, orientation, tuple(2 * h for h in half))
    low, high = box_extent(centre, orientation, half)
    assert low == pytest.approx(tuple(corners.min(axis=0)), abs=1e-9)
    assert high == pytest.approx(tuple(corners.max(axis=0)), abs=1e-9)


@given(hand_x=st.floats(-6.0, 6.0), shift=st.floats(0.0, 3.0))
def test_moving_the_hand_right_raises_x_rl_and_x_lr_by_as_much(hand_x, shift) -> None:
    low, high = (0.0, 1.0, 7.0), (2.0, 2.0, 8.0)
    before = relations(hand_x, 0.0, low, high)
    after = relations(hand_x + shift, 0.0, low, high)
    assert after[0] - before[0] == pytest.approx(shift)
    assert after[1] - before[1] == pytest.approx(shift)
    assert after[2:] == before[2:]


def test_a_resting_block_reads_the_table_height_exactly() -> None:
    """The solver sinks a resting block by 1-2 · 10⁻⁵ units; the sensors do not resolve that."""
    with World(seed=3) as world:
        world.reset()
        heights = {world.step((0.0, 0.0))["z_f"] for _ in range(50)}
        assert world.block_pose()[0][2] - 0.5 < 7.0  # the raw bottom is inside the table
    assert heights == {7.0}
