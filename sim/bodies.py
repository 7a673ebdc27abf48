"""The world's bodies in one PyBullet client, and their description for a 3D view.

Four boxes: the floor, the table top, the block and the hand.  The hand hangs from a fixed,
shapeless base by two prismatic joints (x, then y) under velocity control (docs/design.md).
Only collision shapes are made: the client runs headless (``p.DIRECT``) and the view draws
from :class:`Body` descriptions.  Orientations are PyBullet's ``xyzw`` and named so.
"""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from sim.dimensions import (
    BLOCK_DEPTH,
    BLOCK_HEIGHT,
    BLOCK_MASS,
    FRICTION_BLOCK,
    FRICTION_HAND,
    HAND_HEIGHT,
    HAND_MAX_FORCE,
    HAND_SIZE,
    REACH_X,
    REACH_Y,
    TABLE_HEIGHT,
    TABLE_THICKNESS,
    TABLE_X,
    TABLE_Y,
)
from sim.geometry import QuaternionXYZW, Vector3

IDENTITY_XYZW: QuaternionXYZW = (0.0, 0.0, 0.0, 1.0)
HAND_JOINTS = (0, 1)
"""Joint 0 slides along x, joint 1 (carrying the hand cube) along y."""

FLOOR_SIZE: Vector3 = (40.0, 40.0, 1.0)
TABLE_SIZE: Vector3 = (TABLE_X[1] - TABLE_X[0], TABLE_Y[1] - TABLE_Y[0], TABLE_THICKNESS)
TABLE_POSITION: Vector3 = (
    (TABLE_X[0] + TABLE_X[1]) / 2,
    (TABLE_Y[0] + TABLE_Y[1]) / 2,
    TABLE_HEIGHT - TABLE_THICKNESS / 2,
)
FLOOR_POSITION: Vector3 = (0.0, 0.0, -FLOOR_SIZE[2] / 2)
HAND_BASE: Vector3 = (0.0, 0.0, HAND_HEIGHT)

COLOURS = {
    "floor": (0.55, 0.55, 0.55, 1.0),
    "table": (0.6, 0.42, 0.25, 1.0),
    "block": (0.85, 0.2, 0.15, 1.0),
    "hand": (0.2, 0.45, 0.85, 1.0),
}


@dataclass(frozen=True)
class Body:
    """One body as a 3D view draws it: a box of full extents ``size`` at a pose."""

    name: str
    shape: str
    size: Vector3
    rgba: tuple[float, float, float, float]
    position: Vector3
    orientation_xyzw: QuaternionXYZW


def block_size(length: float) -> Vector3:
    """Full extents of a block of the given length (x); depth and height are 1 [paper]."""
    return (length, BLOCK_DEPTH, BLOCK_HEIGHT)


def _half(size: Vector3) -> list[float]:
    return [extent / 2 for extent in size]


def create_static_box(client: int, size: Vector3, position: Vector3, friction: float) -> int:
    """A fixed box (mass 0): the floor or the table top."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=_half(size), physicsClientId=client)
    body = p.createMultiBody(0.0, shape, basePosition=position, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def create_hand(client: int, position_xy: tuple[float, float]) -> int:
    """The hand: a cube on two prismatic joints, placed at ``position_xy``, limits at its reach."""
    cube = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=_half((HAND_SIZE,) * 3), physicsClientId=client
    )
    hand = p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        basePosition=HAND_BASE,
        linkMasses=[1.0, 1.0],
        linkCollisionShapeIndices=[-1, cube],
        linkVisualShapeIndices=[-1, -1],
        linkPositions=[[0.0, 0.0, 0.0]] * 2,
        linkOrientations=[IDENTITY_XYZW] * 2,
        linkInertialFramePositions=[[0.0, 0.0, 0.0]] * 2,
        linkInertialFrameOrientations=[IDENTITY_XYZW] * 2,
        linkParentIndices=[0, 1],
        linkJointTypes=[p.JOINT_PRISMATIC] * 2,
        linkJointAxis=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        physicsClientId=client,
    )
    for joint, (low, high) in zip(HAND_JOINTS, (REACH_X, REACH_Y), strict=True):
        p.changeDynamics(
            hand, joint, jointLowerLimit=low, jointUpperLimit=high, physicsClientId=client
        )
        p.resetJointState(hand, joint, position_xy[joint], physicsClientId=client)
    p.changeDynamics(hand, HAND_JOINTS[1], lateralFriction=FRICTION_HAND, physicsClientId=client)
    # A velocity motor with zero target holds the hand still until the first command.
    p.setJointMotorControlArray(
        hand,
        HAND_JOINTS,
        p.VELOCITY_CONTROL,
        targetVelocities=[0.0, 0.0],
        forces=[HAND_MAX_FORCE] * 2,
        physicsClientId=client,
    )
    return hand


def create_block(client: int, length: float, position: Vector3) -> int:
    """A block of the given length resting upright at ``position``."""
    shape = p.createCollisionShape(
        p.GEOM_BOX, halfExtents=_half(block_size(length)), physicsClientId=client
    )
    body = p.createMultiBody(BLOCK_MASS, shape, basePosition=position, physicsClientId=client)
    # Sleeping stops the solver's slow creep of a resting block (about 1e-6 units a step, with a
    # slow spin); the hand's contact wakes it.
    p.changeDynamics(
        body,
        -1,
        lateralFriction=FRICTION_BLOCK,
        activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
        physicsClientId=client,
    )
    return body


def remove_block(client: int, body: int) -> None:
    """Remove a block.

    Its collision shape stays: PyBullet refuses ``removeCollisionShape`` after ``removeBody``
    ("it is used"), and a shape is a few hundred bytes, one per replacement.
    """
    p.removeBody(body, physicsClientId=client)
