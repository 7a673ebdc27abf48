"""Random placement of the hand and of a new block (paper Section IV-A; docs/design.md).

A new block has a length drawn uniformly from [1, 3] [paper] and rests upright at a uniformly
random place on the table, inside the hand's reach, at least ``PLACEMENT_MARGIN`` inside the
edges and at least ``PLACEMENT_GAP`` from the hand.  Pure functions of a ``np.random.Generator``.
"""

from __future__ import annotations

import numpy as np

from sim.dimensions import (
    BLOCK_DEPTH,
    BLOCK_HEIGHT,
    BLOCK_LENGTH_RANGE,
    HAND_HEIGHT,
    HAND_SIZE,
    PLACEMENT_GAP,
    PLACEMENT_MARGIN,
    REACH_X,
    REACH_Y,
    TABLE_HEIGHT,
    TABLE_X,
    TABLE_Y,
)
from sim.geometry import Vector3, boxes_overlap

MAX_PLACEMENT_TRIES = 1000
REACH_OVERLAP = 0.1


class PlacementError(RuntimeError):
    """No place for a block was found that keeps clear of the hand (cannot happen on this table)."""


def random_hand_position(rng: np.random.Generator) -> tuple[float, float]:
    """A hand position drawn uniformly over its reach."""
    return float(rng.uniform(*REACH_X)), float(rng.uniform(*REACH_Y))


def hand_bounds(hand_x: float, hand_y: float) -> tuple[Vector3, Vector3]:
    """The hand cube's lowest and highest corners."""
    half = HAND_SIZE / 2
    return (
        (hand_x - half, hand_y - half, HAND_HEIGHT - half),
        (hand_x + half, hand_y + half, HAND_HEIGHT + half),
    )


def random_block(rng: np.random.Generator, hand_x: float, hand_y: float) -> tuple[float, Vector3]:
    """``(length, centre)`` of a new block on the table, clear of the hand at (hand_x, hand_y)."""
    length = float(rng.uniform(*BLOCK_LENGTH_RANGE))
    hand_low, hand_high = hand_bounds(hand_x, hand_y)
    half = (length / 2, BLOCK_DEPTH / 2, BLOCK_HEIGHT / 2)
    for _ in range(MAX_PLACEMENT_TRIES):
        centre = (
            float(
                rng.uniform(
                    TABLE_X[0] + PLACEMENT_MARGIN + half[0], TABLE_X[1] - PLACEMENT_MARGIN - half[0]
                )
            ),
            float(
                rng.uniform(
                    TABLE_Y[0] + PLACEMENT_MARGIN + half[1], TABLE_Y[1] - PLACEMENT_MARGIN - half[1]
                )
            ),
            TABLE_HEIGHT + half[2],
        )
        low = (centre[0] - half[0], centre[1] - half[1], centre[2] - half[2])
        high = (centre[0] + half[0], centre[1] + half[1], centre[2] + half[2])
        if not boxes_overlap(low, high, hand_low, hand_high, gap=PLACEMENT_GAP):
            return length, centre
    raise PlacementError(f"no place for a block of length {length:.2f} clear of the hand")


def in_reach(block_low: Vector3, block_high: Vector3) -> bool:
    """Whether the hand, somewhere in its reach, can push a block with these bounds.

    Vertically the two must overlap by more than ``REACH_OVERLAP``: a block resting on top of
    the hand touches it but cannot be pushed.
    """
    half = HAND_SIZE / 2
    reach_low = (REACH_X[0] - half, REACH_Y[0] - half, HAND_HEIGHT - half + REACH_OVERLAP)
    reach_high = (REACH_X[1] + half, REACH_Y[1] + half, HAND_HEIGHT + half - REACH_OVERLAP)
    return boxes_overlap(block_low, block_high, reach_low, reach_high)
