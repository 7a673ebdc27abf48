"""The table-top world: a hand that pushes blocks off a table (paper Section IV-A, Fig. 2).

One PyBullet client per :class:`World` (``p.DIRECT``, no global state).  Each :meth:`World.step`
applies the motor commands ``u_x, u_y ∈ [−1, 1]`` as target velocities of the hand's two
prismatic joints (``HAND_MAX_SPEED`` units/s at 1), advances 0.05 s of simulated time in
``substeps`` physics substeps (one ``stepSimulation`` call), and returns the readings of the
visible variables (:mod:`sim.variables`), each continuous one rounded to the sensors' resolution
(``SENSOR_DECIMALS``, 10⁻³ units).

Block life cycle [paper]: a block on the floor (``bang``) is replaced at the start of the next
step, so ``bang`` is seen for exactly one step; a block out of the hand's reach without touching
the floor is replaced after ``OUT_OF_REACH_STEPS``.  The new block has a new random length and a
random place on the table clear of the hand (:mod:`sim.placement`).  ``blocks_replaced`` and
``replacement_reasons`` (``"fell"``, ``"out_of_reach"``) count replacements over the world's life
(``reset`` does not clear them: an evaluation may reset the learner's world); ``block_moved_steps``
counts the steps on which the block moved (how much the hand plays with it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pybullet as p

from sim.bodies import (
    COLOURS,
    FLOOR_POSITION,
    FLOOR_SIZE,
    HAND_JOINTS,
    IDENTITY_XYZW,
    TABLE_POSITION,
    TABLE_SIZE,
    Body,
    block_size,
    create_block,
    create_hand,
    create_static_box,
    remove_block,
)
from sim.dimensions import (
    BANG_HEIGHT,
    DEFAULT_SUBSTEPS,
    FRICTION_TABLE,
    GRAVITY,
    HAND_HEIGHT,
    HAND_MAX_FORCE,
    HAND_MAX_SPEED,
    HAND_SIZE,
    OUT_OF_REACH_STEPS,
    REACH_X,
    REACH_Y,
    SENSOR_DECIMALS,
    STEP_SECONDS,
)
from sim.geometry import QuaternionXYZW, Vector3, box_extent, relations
from sim.placement import in_reach, random_block, random_hand_position
from sim.variables import (
    MOTOR_NAMES,
    REPLACED,
    VARIABLE_NAMES,
    Variable,
    check_sensor_names,
    visible_variables,
)

Pose = tuple[Vector3, QuaternionXYZW]
YAW_TOLERANCE = 1e-9
"""A block turned by less than this about the vertical (radians) is left as it is."""
BLOCK_MOVED = 0.01
"""A step on which the block's centre moves more than this (units, in any axis) counts in
``World.block_moved_steps``: the direction dead-band of §1."""
REPLACEMENT_REASONS = ("fell", "out_of_reach")
_FORCES = [HAND_MAX_FORCE, HAND_MAX_FORCE]


class WorldNotResetError(RuntimeError):
    """The world was stepped or described before its first :meth:`World.reset`."""


class WorldClosedError(RuntimeError):
    """The world was used after :meth:`World.close`."""


def parse_motors(motors: Mapping[str, float] | Sequence[float]) -> tuple[float, float]:
    """``(u_x, u_y)`` from a mapping by name or a sequence of two, clipped to [−1, 1].

    Raises ``ValueError`` for a wrong shape, missing or unknown names, NaN or infinity.
    """
    if isinstance(motors, Mapping):
        if set(motors) != set(MOTOR_NAMES):
            raise ValueError(
                f"motor commands must name exactly {', '.join(MOTOR_NAMES)}; got {sorted(motors)}"
            )
        values: Any = (motors["u_x"], motors["u_y"])
    else:
        values = np.asarray(motors, dtype=float)
        if values.shape != (2,):
            raise ValueError(
                f"motor commands must have shape (2,) for (u_x, u_y); got {values.shape}"
            )
    u_x, u_y = float(values[0]), float(values[1])
    if not (math.isfinite(u_x) and math.isfinite(u_y)):
        raise ValueError(f"motor commands must be finite; got u_x={u_x}, u_y={u_y}")
    return min(1.0, max(-1.0, u_x)), min(1.0, max(-1.0, u_y))


def _limited_velocity(command: float, position: float, reach: tuple[float, float]) -> float:
    """Target velocity for a command, slowed so the hand stops at its reach within one step."""
    velocity = HAND_MAX_SPEED * command
    slowest = (reach[0] - position) / STEP_SECONDS
    fastest = (reach[1] - position) / STEP_SECONDS
    return min(fastest, max(slowest, velocity))


class World:
    """The paper's table-top world in its own headless PyBullet client (docs/design.md)."""

    motor_names: tuple[str, ...] = MOTOR_NAMES

    def __init__(
        self, seed: int | None = None, hidden: Sequence[str] = (), substeps: int = DEFAULT_SUBSTEPS
    ) -> None:
        if int(substeps) < 1:
            raise ValueError(f"substeps must be at least 1; got {substeps}")
        self.substeps = int(substeps)
        self._hidden = set(check_sensor_names(hidden))
        self._update_visible()
        self._rng = np.random.default_rng(seed)
        self._client: int | None = p.connect(p.DIRECT)
        self._ready = False
        self.blocks_replaced = 0
        self.replacement_reasons: dict[str, int] = dict.fromkeys(REPLACEMENT_REASONS, 0)
        self.scene_version = 0
        self.steps = 0
        self.block_moved_steps = 0

    # -- variables -------------------------------------------------------------------------

    def _update_visible(self) -> None:
        self.variables: tuple[Variable, ...] = visible_variables(self._hidden)
        self.variable_names: tuple[str, ...] = tuple(v.name for v in self.variables)
        self._all_visible = not self._hidden

    @property
    def hidden(self) -> tuple[str, ...]:
        """The hidden variables, in the world's order."""
        return tuple(name for name in VARIABLE_NAMES if name in self._hidden)

    def reveal(self, names: Sequence[str]) -> None:
        """Make hidden variables visible from the next reading on (transfer, phase 2)."""
        self._hidden -= set(check_sensor_names(names))
        self._update_visible()

    # -- life cycle ------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> dict[str, float]:
        """Rebuild the scene with the hand and a new block at random places; return the reading.

        With a seed, the world's generator restarts from it, so the same seed and motor
        sequence replay bit for bit whatever happened before.
        """
        client = self._require_client()
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        p.resetSimulation(physicsClientId=client)
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=client)
        p.setPhysicsEngineParameter(
            fixedTimeStep=STEP_SECONDS, numSubSteps=self.substeps, physicsClientId=client
        )
        create_static_box(client, FLOOR_SIZE, FLOOR_POSITION, FRICTION_TABLE)
        create_static_box(client, TABLE_SIZE, TABLE_POSITION, FRICTION_TABLE)
        hand_x, hand_y = random_hand_position(self._rng)
        self._hand = create_hand(client, (hand_x, hand_y))
        self._block: int | None = None
        self._place_block(hand_x, hand_y)
        self._command = (0.0, 0.0)
        self._ready = True
        return self._sense()

    def close(self) -> None:
        """Disconnect the physics client; safe to call twice."""
        if self._client is not None:
            p.disconnect(physicsClientId=self._client)
            self._client = None
            self._ready = False

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn pybullet down
            pass

    def _require_client(self) -> int:
        if self._client is None:
            raise WorldClosedError("the world is closed; make a new World")
        return self._client

    def _require_ready(self) -> int:
        client = self._require_client()
        if not self._ready:
            raise WorldNotResetError("call reset() before step(), poses() or scene()")
        return client

    # -- block life cycle ------------------------------------------------------------------

    def _place_block(self, hand_x: float, hand_y: float) -> None:
        client = self._require_client()
        if self._block is not None:
            remove_block(client, self._block)
        self.block_length, position = random_block(self._rng, hand_x, hand_y)
        size = block_size(self.block_length)
        self._block_half = (size[0] / 2, size[1] / 2, size[2] / 2)
        self._block = create_block(client, self.block_length, position)
        self._block_pose: Pose = (position, IDENTITY_XYZW)
        self._new_block = True
        self._steps_out_of_reach = 0
        self.scene_version += 1

    def _replace_block(self, reason: str) -> None:
        self._place_block(self._hand_x, self._hand_y)
        self.blocks_replaced += 1
        self.replacement_reasons[reason] += 1

    def _replace_if_due(self) -> None:
        if self._bang:
            self._replace_block("fell")
        elif self._steps_out_of_reach >= OUT_OF_REACH_STEPS:
            self._replace_block("out_of_reach")

    # -- stepping --------------------------------------------------------------------------

    def step(self, motors: Mapping[str, float] | Sequence[float]) -> dict[str, float]:
        """Apply motor commands (clipped to [−1, 1]) for one 0.05 s step; return the reading."""
        client = self._require_ready()
        u_x, u_y = parse_motors(motors)
        self._replace_if_due()
        self._command = (u_x, u_y)
        p.setJointMotorControlArray(
            self._hand,
            HAND_JOINTS,
            p.VELOCITY_CONTROL,
            targetVelocities=[
                _limited_velocity(u_x, self._hand_x, REACH_X),
                _limited_velocity(u_y, self._hand_y, REACH_Y),
            ],
            forces=_FORCES,
            physicsClientId=client,
        )
        p.stepSimulation(physicsClientId=client)
        pose = self._unturn_block(client)
        self.steps += 1
        return self._sense(pose)

    def _unturn_block(self, client: int) -> Pose:
        """Take out any turn of the block about the vertical (yaw), keeping its tipping (roll,
        pitch), position and velocity: the block's sides stay parallel to the table's edges, so
        ``x_rl``, ``x_lr`` and ``y_tb`` measure its sides, as in the paper's Fig. 2 (README,
        *The world*). Returns the block's pose, read once for this and :meth:`_sense`."""
        pose = p.getBasePositionAndOrientation(self._block, physicsClientId=client)
        position, orientation = pose
        roll, pitch, yaw = p.getEulerFromQuaternion(orientation)
        if abs(yaw) < YAW_TOLERANCE:
            return pose
        linear, angular = p.getBaseVelocity(self._block, physicsClientId=client)
        p.resetBasePositionAndOrientation(
            self._block,
            position,
            p.getQuaternionFromEuler((roll, pitch, 0.0)),
            physicsClientId=client,
        )
        p.resetBaseVelocity(
            self._block, linear, (angular[0], angular[1], 0.0), physicsClientId=client
        )
        return p.getBasePositionAndOrientation(self._block, physicsClientId=client)

    def _sense(self, pose: Pose | None = None) -> dict[str, float]:
        """The reading after a step; ``pose``: the block's, when the caller has just read it."""
        client = self._client
        (joint_x, joint_y) = p.getJointStates(self._hand, HAND_JOINTS, physicsClientId=client)
        # The reach limits hold to rounding (≈1e-15); clamping keeps readings inside the ranges.
        self._hand_x = hand_x = min(REACH_X[1], max(REACH_X[0], joint_x[0]))
        self._hand_y = hand_y = min(REACH_Y[1], max(REACH_Y[0], joint_y[0]))
        if pose is None:
            pose = p.getBasePositionAndOrientation(self._block, physicsClientId=client)
        before = self._block_pose[0]
        if max(abs(pose[0][i] - before[i]) for i in range(3)) > BLOCK_MOVED:
            self.block_moved_steps += 1
        self._block_pose = pose
        low, high = box_extent(pose[0], pose[1], self._block_half)
        # The block's x and y sides from its centre and its own size (as if upright): the
        # corners of a tipping block sweep outward, and read from its tilted bounds it would
        # seem to move toward both side edges at once as it falls (README, *The world*).
        # z_f stays the lowest corner's height, so a tipping block is seen to start falling.
        centre, half = pose[0], self._block_half
        upright_low = (centre[0] - half[0], centre[1] - half[1], centre[2] - half[2])
        upright_high = (centre[0] + half[0], centre[1] + half[1], centre[2] + half[2])
        x_rl, x_lr, y_tb, _, e_l, e_r, e_t = relations(hand_x, hand_y, upright_low, upright_high)
        z_f = low[2]
        self._bang = bang = z_f < BANG_HEIGHT
        if bang or in_reach(low, high):
            self._steps_out_of_reach = 0
        else:
            self._steps_out_of_reach += 1
        reading = {
            "u_x": self._command[0],
            "u_y": self._command[1],
            "h_x": round(hand_x, SENSOR_DECIMALS),
            "h_y": round(hand_y, SENSOR_DECIMALS),
            "x_rl": round(x_rl, SENSOR_DECIMALS),
            "x_lr": round(x_lr, SENSOR_DECIMALS),
            "y_tb": round(y_tb, SENSOR_DECIMALS),
            "z_f": round(z_f, SENSOR_DECIMALS),
            "bang": 1.0 if bang else 0.0,
            "e_l": round(e_l, SENSOR_DECIMALS),
            "e_r": round(e_r, SENSOR_DECIMALS),
            "e_t": round(e_t, SENSOR_DECIMALS),
        }
        if not self._all_visible:
            reading = {name: reading[name] for name in self.variable_names}
        if self._new_block:
            # the block's readings jump to a new block: no change of the one tracked
            reading[REPLACED] = 1.0
            self._new_block = False
        return reading

    # -- state for observers ---------------------------------------------------------------

    @property
    def ready(self) -> bool:
        """Whether the world has been reset and not closed (so it can step)."""
        return self._ready

    @property
    def block_on_floor(self) -> bool:
        """Whether the block touches the floor now (``bang``, even while ``bang`` is hidden)."""
        self._require_ready()
        return self._bang

    def hand_position(self) -> tuple[float, float]:
        """The hand's centre ``(h_x, h_y)`` after the last step."""
        self._require_ready()
        return self._hand_x, self._hand_y

    def block_pose(self) -> Pose:
        """The block's centre and orientation (xyzw) after the last step."""
        self._require_ready()
        return self._block_pose

    def poses(self) -> dict[str, Pose]:
        """Every body's pose after the last step, from cached state (no physics query)."""
        self._require_ready()
        return {
            "floor": (FLOOR_POSITION, IDENTITY_XYZW),
            "table": (TABLE_POSITION, IDENTITY_XYZW),
            "block": self._block_pose,
            "hand": ((self._hand_x, self._hand_y, HAND_HEIGHT), IDENTITY_XYZW),
        }

    def scene(self) -> list[Body]:
        """Every body with its shape, full size, colour and current pose, for a 3D view.

        The block's size changes when it is replaced; ``scene_version`` counts such changes.
        """
        poses = self.poses()
        sizes = {
            "floor": FLOOR_SIZE,
            "table": TABLE_SIZE,
            "block": block_size(self.block_length),
            "hand": (HAND_SIZE,) * 3,
        }
        return [Body(name, "box", sizes[name], COLOURS[name], *poses[name]) for name in sizes]
