"""The table-top world's fixed dimensions (docs/design.md; paper Section IV-A, Fig. 2).

Units: 1 unit = 1 dm, so gravity is 98 units/s².  One agent step is 0.05 s of simulated time
(the paper's ≈48 ms timestep), made of physics substeps.  Everything here is a constant of the
world, not a learning parameter.
"""

from __future__ import annotations

GRAVITY = 98.0
"""Downward acceleration, units/s² (9.8 m/s² with 1 unit = 1 dm)."""

STEP_SECONDS = 0.05
"""Simulated time of one agent step."""

DEFAULT_SUBSTEPS = 12
"""Physics substeps per agent step (12 × 1/240 s)."""

TABLE_X = (-5.0, 5.0)
"""The table top's left and right edges."""

TABLE_Y = (0.0, 5.0)
"""The table top's near and far edges."""

TABLE_HEIGHT = 7.0
"""Height of the table's surface above the floor."""

TABLE_THICKNESS = 0.5

BLOCK_LENGTH_RANGE = (1.0, 3.0)
"""A block's length along x is drawn uniformly from this range [paper]."""

BLOCK_DEPTH = 1.0
BLOCK_HEIGHT = 1.0
BLOCK_MASS = 1.0

HAND_SIZE = 0.8
"""Edge of the hand cube.  It rides 0.1 above the table, at the block's height, so it pushes."""

HAND_HEIGHT = TABLE_HEIGHT + BLOCK_HEIGHT / 2
"""Height of the hand's centre (the block's centre height when it rests on the table)."""

HAND_MAX_SPEED = 5.0
"""Target speed, units/s, of a motor command of magnitude 1."""

HAND_MAX_FORCE = 1000.0
"""Force limit of each velocity-controlled joint: far above the block's friction (≈35)."""

REACH_X = (-6.0, 6.0)
"""Range of the hand's centre in x: past both side edges, so it can push a block off either and
get behind a block at an edge (a block's side is at least 4.75 from the centre: 0.85 of
run-up).  Was (−6.5, 6.5): a babbling hand is pressed against a reach limit a third of its
steps, and the smaller reach (with REACH_Y) doubles the lined-up pushes a babble makes
(20 000 steps, seeds 0-1: 12 / 8 right / left pushes → 20 / 21; README, *The world*)."""

REACH_Y = (-1.5, 5.5)
"""Range of the hand's centre in y: past the far edge, so it can push a block off it, and 1.5
before the near edge, so it can line up with a block there.  Was (−2, 6)."""

SENSOR_DECIMALS = 3
"""The sensors resolve 10⁻³ units (0.1 mm): every continuous reading is rounded to this many
decimals.  Finer differences are the physics solver's, not the world's: a block resting on the
table reads 6.99998 to 6.99999 (it sinks into the table by the solver's contact slop), a pushed one
6.9998, and without rounding the agent learned landmarks on ``z_f`` inside that band (seen in 11 of
20 agents of a study), so "below the table" took in resting blocks."""

BANG_HEIGHT = 0.05
"""``bang`` is true while the block's lowest point is below this height [paper]."""

OUT_OF_REACH_STEPS = 20
"""Steps a block may stay out of the hand's reach, without touching the floor, before it is
replaced (a falling block reaches the floor in about 8 steps, so it is never cut short)."""

PLACEMENT_MARGIN = 0.25
"""A new block is placed at least this far inside the table's edges."""

PLACEMENT_GAP = 0.2
"""A new block is placed at least this far from the hand."""

FRICTION_TABLE = 0.6
FRICTION_BLOCK = 0.1
FRICTION_HAND = 0.2
"""Bullet multiplies the two bodies' coefficients: block on table 0.06, so a block hit at full
speed slides on for about 2 units after the hand stops (the paper's task is to *hit* the block off
the table); hand on block 0.02 (the hand slides along a side)."""
