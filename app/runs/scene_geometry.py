"""The fixed geometry the 3D timeline draws around the recorded poses (paper's Fig. 2).

The world itself is a table top, a floor, a block and a hand (:mod:`sim.bodies`); the robot that
moves the hand is drawn, not simulated: a torso behind the table's near edge and a 2-dof arm
from its shoulder to the hand (the browser bends the elbow upward so both links keep their
lengths).  The table stands on four legs.  Units are the world's (1 unit = 1 dm).
"""

from __future__ import annotations

from sim.bodies import COLOURS
from sim.dimensions import (
    BLOCK_DEPTH,
    BLOCK_HEIGHT,
    HAND_HEIGHT,
    HAND_SIZE,
    REACH_X,
    REACH_Y,
    TABLE_HEIGHT,
    TABLE_THICKNESS,
    TABLE_X,
    TABLE_Y,
)

LEG = 0.4
TORSO_SIZE = (3.0, 1.6, 5.0)
DRAWN_FLOOR = ((0.0, 0.5, -0.1), (22.0, 17.0, 0.2))
"""The floor as drawn (centre, size): the part around the table (the world's is 40 × 40)."""
TORSO_GAP = 1.2
"""Space between the hand's nearest reach and the torso's front."""


def _box(name: str, centre, size, colour) -> dict:
    return {"name": name, "centre": list(centre), "size": list(size), "colour": colour}


def _hex(rgba) -> str:
    return "#" + "".join(f"{round(c * 255):02x}" for c in rgba[:3])


def geometry() -> dict:
    """Boxes of the fixed bodies and the robot's measures."""
    top = TABLE_HEIGHT
    legs = [
        _box(
            f"leg {i}",
            (x, y, (top - TABLE_THICKNESS) / 2),
            (LEG, LEG, top - TABLE_THICKNESS),
            "#7a5534",
        )
        for i, (x, y) in enumerate(
            (x, y)
            for x in (TABLE_X[0] + LEG, TABLE_X[1] - LEG)
            for y in (TABLE_Y[0] + LEG, TABLE_Y[1] - LEG)
        )
    ]
    torso_y = REACH_Y[0] - HAND_SIZE / 2 - TORSO_GAP - TORSO_SIZE[1] / 2
    torso_z = HAND_HEIGHT + 1.0
    shoulder = (0.0, torso_y + TORSO_SIZE[1] / 2, torso_z + TORSO_SIZE[2] / 2 - 0.6)
    far = max(
        ((x - shoulder[0]) ** 2 + (y - shoulder[1]) ** 2 + (HAND_HEIGHT - shoulder[2]) ** 2) ** 0.5
        for x in REACH_X
        for y in REACH_Y
    )
    fixed = [
        _box("floor", DRAWN_FLOOR[0], DRAWN_FLOOR[1], _hex(COLOURS["floor"])),
        _box(
            "table",
            (sum(TABLE_X) / 2, sum(TABLE_Y) / 2, top - TABLE_THICKNESS / 2),
            (TABLE_X[1] - TABLE_X[0], TABLE_Y[1] - TABLE_Y[0], TABLE_THICKNESS),
            _hex(COLOURS["table"]),
        ),
        *legs,
        _box("torso", (0.0, torso_y, torso_z), TORSO_SIZE, "#5d6d7e"),
        _box("head", (0.0, torso_y, torso_z + TORSO_SIZE[2] / 2 + 0.8), (1.4, 1.4, 1.4), "#85929e"),
    ]
    return {
        "fixed": fixed,
        "shoulder": list(shoulder),
        "arm_link": round(far / 2 + 0.05, 3),
        "arm_width": 0.45,
        "hand_size": HAND_SIZE,
        "hand_height": HAND_HEIGHT,
        "block_depth": BLOCK_DEPTH,
        "block_height": BLOCK_HEIGHT,
        "reach_x": list(REACH_X),
        "reach_y": list(REACH_Y),
        "table_x": list(TABLE_X),
        "table_y": list(TABLE_Y),
        "table_height": TABLE_HEIGHT,
        "colours": {"block": _hex(COLOURS["block"]), "hand": _hex(COLOURS["hand"])},
    }
