"""The paper's relational variables as pure functions of the hand's and block's poses.

Paper Section IV-A, Fig. 2: ``x_rl`` is the x of the hand's right side in a frame whose origin
is the block's left side; ``x_lr`` the x of the hand's left side relative to the block's right
side; ``y_tb`` the y of the hand's far (top) side relative to the block's near (bottom) side;
``z_f`` the block's distance to the floor; ``e_l, e_r, e_t`` the distance from the closest part
of the block to the table's left, right and far edge (negative once that part is past the edge).
A block that tips or turns is measured by its axis-aligned extent, i.e. by its corners.
"""

from __future__ import annotations

from sim.dimensions import HAND_SIZE, TABLE_X, TABLE_Y

Vector3 = tuple[float, float, float]
QuaternionXYZW = tuple[float, float, float, float]

_HALF_HAND = HAND_SIZE / 2


def box_extent(
    position: Vector3, orientation_xyzw: QuaternionXYZW, half_size: Vector3
) -> tuple[Vector3, Vector3]:
    """The lowest and highest corner coordinates of a box (its axis-aligned bounds).

    Each bound's half width is ``Σ_j |R_ij| · half_size_j`` for the box's rotation ``R``.
    """
    x, y, z, w = orientation_xyzw
    hx, hy, hz = half_size
    rows = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
    half = [abs(a) * hx + abs(b) * hy + abs(c) * hz for a, b, c in rows]
    low = (position[0] - half[0], position[1] - half[1], position[2] - half[2])
    high = (position[0] + half[0], position[1] + half[1], position[2] + half[2])
    return low, high


def relations(
    hand_x: float, hand_y: float, block_low: Vector3, block_high: Vector3
) -> tuple[float, float, float, float, float, float, float]:
    """``(x_rl, x_lr, y_tb, z_f, e_l, e_r, e_t)`` from the hand's centre and the block's bounds."""
    return (
        hand_x + _HALF_HAND - block_low[0],
        hand_x - _HALF_HAND - block_high[0],
        hand_y + _HALF_HAND - block_low[1],
        block_low[2],
        block_low[0] - TABLE_X[0],
        TABLE_X[1] - block_high[0],
        TABLE_Y[1] - block_high[1],
    )


def boxes_overlap(
    low_a: Vector3, high_a: Vector3, low_b: Vector3, high_b: Vector3, gap: float = 0.0
) -> bool:
    """Whether two axis-aligned boxes come closer than ``gap`` in every axis (i.e. overlap)."""
    return all(low_a[i] < high_b[i] + gap and low_b[i] < high_a[i] + gap for i in range(3))
