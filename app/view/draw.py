"""The scene of the paper's Fig. 2 in viser: the fixed bodies once, the moving ones per frame.

The fixed bodies (floor, table on its legs, torso and head) come from
:func:`app.runs.scene_geometry.geometry` and are added once to the server's scene, shared by
every client.  Each client (each browser tab) gets its own :class:`Bodies`: the block, the hand,
the 2-dof arm from the shoulder to the hand (drawn, not simulated: the elbow bends upward so both
links keep their length) and the agent's landmarks as faint planes.  A recording
(:mod:`app.view.export`) draws the same :class:`Bodies` into the server's own scene.

Rotations: the record's are PyBullet's ``xyzw``, viser's ``wxyz``; converted here only.
Units are the world's (1 unit = 1 dm).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from viser import transforms

BANG_COLOUR = (250, 200, 20)
PLAN_COLOUR = (40, 170, 80)
BABBLE_COLOUR = (140, 140, 150)
ARM_COLOUR = (123, 138, 153)
HAND_BLOCK_COLOUR = (42, 111, 219)
BLOCK_EDGE_COLOUR = (230, 126, 34)
LANDMARK_REACH = 8.0
"""Landmarks further than this from 0 are not drawn (they lie off the table)."""
LANDMARK_OPACITY = 0.25
CAMERA_POSITION = (14.0, -7.0, 14.0)
CAMERA_LOOK_AT = (0.0, 1.5, 6.5)


def rgb(colour: str | Sequence[float]) -> tuple[int, int, int]:
    """``#7a5534`` or an RGB(A) tuple in 0–1 or 0–255 → a 0–255 RGB tuple."""
    if isinstance(colour, str):
        text = colour.lstrip("#")
        return tuple(int(text[i : i + 2], 16) for i in (0, 2, 4))  # type: ignore[return-value]
    scale = 255 if max(colour[:3]) <= 1.0 else 1
    return tuple(int(round(c * scale)) for c in colour[:3])  # type: ignore[return-value]


def wxyz(xyzw: Sequence[float]) -> tuple[float, float, float, float]:
    """A PyBullet quaternion (x, y, z, w) as viser's (w, x, y, z)."""
    x, y, z, w = (float(v) for v in xyzw)
    return (w, x, y, z)


@dataclass(frozen=True)
class Frame:
    """One recorded step: the record's columns (app/runs/record.py) and the agent's focus."""

    step: int
    hand_x: float
    hand_y: float
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float
    length: float
    flags: int
    exploration: str
    stack: tuple[str, ...]

    @property
    def bang(self) -> bool:
        return bool(self.flags & 1)

    @property
    def new_block(self) -> bool:
        return bool(self.flags & 2)


@dataclass(frozen=True)
class Box:
    """A box to draw: centre, size, orientation (wxyz), colour."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]
    colour: tuple[int, int, int]
    rotation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def add_fixed(scene: Any, geometry: Mapping[str, Any]) -> None:
    """The fixed bodies, up direction +z, and lights, into ``scene`` (a viser ``SceneApi``)."""
    scene.set_up_direction("+z")
    for body in geometry["fixed"]:
        scene.add_box(
            f"/world/{body['name'].replace(' ', '_')}",
            color=rgb(body["colour"]),
            dimensions=tuple(body["size"]),
            position=tuple(body["centre"]),
        )


def elbow(shoulder: np.ndarray, hand: np.ndarray, link: float) -> np.ndarray:
    """The elbow of a two-link arm of equal links from the shoulder to the hand, bent upward."""
    d = hand - shoulder
    distance = float(np.linalg.norm(d)) or 1e-6
    reach = min(distance, 2 * link - 1e-6)
    rise = max(0.0, link * link - (reach / 2) ** 2) ** 0.5
    up = np.array([0.0, 0.0, 1.0]) - d * (d[2] / distance**2)
    norm = float(np.linalg.norm(up))
    up = np.array([0.0, 0.0, 1.0]) if norm < 1e-6 else up / norm
    return shoulder + d / 2 + up * rise


def segment(start: np.ndarray, end: np.ndarray, width: float, colour) -> Box:
    """A bar of square section ``width`` from ``start`` to ``end``."""
    along = end - start
    length = float(np.linalg.norm(along)) or 1e-6
    u = along / length
    v = np.cross(u, [0.0, 0.0, 1.0])
    v = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(v) < 1e-6 else v / np.linalg.norm(v)
    w = np.cross(u, v)
    rotation = transforms.SO3.from_matrix(np.stack([u, v, w], axis=1)).wxyz
    centre = (start + end) / 2
    return Box(
        (float(centre[0]), float(centre[1]), float(centre[2])),
        (length, width, width),
        colour,
        (float(rotation[0]), float(rotation[1]), float(rotation[2]), float(rotation[3])),
    )


def moving_boxes(geometry: Mapping[str, Any], frame: Frame) -> dict[str, Box]:
    """The block, the hand and the two arm links at ``frame``."""
    g = geometry
    hand = np.array([frame.hand_x, frame.hand_y, g["hand_height"]], dtype=float)
    shoulder = np.array(g["shoulder"], dtype=float)
    bend = elbow(shoulder, hand, g["arm_link"])
    block_colour = BANG_COLOUR if frame.bang else rgb(g["colours"]["block"])
    size = g["hand_size"]
    return {
        "block": Box(
            (frame.x, frame.y, frame.z),
            (frame.length, g["block_depth"], g["block_height"]),
            block_colour,
            wxyz((frame.qx, frame.qy, frame.qz, frame.qw)),
        ),
        "hand": Box(
            (frame.hand_x, frame.hand_y, g["hand_height"]),
            (size, size, size),
            PLAN_COLOUR if frame.stack else BABBLE_COLOUR,
        ),
        "upper_arm": segment(shoulder, bend, g["arm_width"], ARM_COLOUR),
        "forearm": segment(bend, hand, g["arm_width"] * 0.8, ARM_COLOUR),
    }


def landmark_planes(
    geometry: Mapping[str, Any], frame: Frame, landmarks: Mapping[str, Sequence[float]]
) -> list[Box]:
    """The agent's landmarks where the world is: blue where the hand's side would meet a
    landmark of ``x_rl``, ``x_lr`` or ``y_tb`` (only within the hand's reach), orange beside the
    block where its side would meet one of ``e_l``, ``e_r``, ``e_t``."""
    g = geometry
    top = g["table_height"]
    half = frame.length / 2
    left, right = frame.x - half, frame.x + half
    near, far = frame.y - g["block_depth"] / 2, frame.y + g["block_depth"] / 2
    table_left, table_right = g["table_x"]
    table_far = g["table_y"][1]
    side = g["hand_size"] / 2
    reach_x = (g["reach_x"][0] - side, g["reach_x"][1] + side)
    reach_y = (g["reach_y"][0] - side, g["reach_y"][1] + side)

    def across(x: float, y0: float, y1: float, colour) -> Box:
        return Box((x, (y0 + y1) / 2, top + 0.6), (0.03, y1 - y0, 1.2), colour)

    def along(y: float, x0: float, x1: float, colour) -> Box:
        return Box(((x0 + x1) / 2, y, top + 0.6), (x1 - x0, 0.03, 1.2), colour)

    planes: list[Box] = []
    for name, values in landmarks.items():
        for value in values:
            if value is None or abs(value) > LANDMARK_REACH:
                continue
            if name in ("x_rl", "x_lr"):
                at = (left if name == "x_rl" else right) + value
                if reach_x[0] <= at <= reach_x[1]:
                    planes.append(across(at, near - 1, far + 1, HAND_BLOCK_COLOUR))
            elif name == "y_tb":
                at = near + value
                if reach_y[0] <= at <= reach_y[1]:
                    planes.append(along(at, left - 1, right + 1, HAND_BLOCK_COLOUR))
            elif name == "e_l":
                planes.append(across(table_left + value, near - 0.5, far + 0.5, BLOCK_EDGE_COLOUR))
            elif name == "e_r":
                planes.append(across(table_right - value, near - 0.5, far + 0.5, BLOCK_EDGE_COLOUR))
            elif name == "e_t":
                planes.append(along(table_far - value, left - 0.5, right + 0.5, BLOCK_EDGE_COLOUR))
    return planes


class Bodies:
    """The moving bodies in one scene (a client's, or the server's for a recording): each
    handle is sent only what changed since the last frame."""

    def __init__(self, scene: Any, geometry: Mapping[str, Any], prefix: str = "/run"):
        self.scene = scene
        self.geometry = geometry
        self.prefix = prefix
        self._handles: dict[str, Any] = {}
        self._shown: dict[str, Box] = {}
        self._planes: list[Any] = []
        self._plane_boxes: list[Box | None] = []

    def show(self, frame: Frame, landmarks: Mapping[str, Sequence[float]] | None) -> int:
        """Draw ``frame`` (and ``landmarks`` as planes, when given); the number of planes."""
        for name, box in moving_boxes(self.geometry, frame).items():
            self._put(name, box)
        planes = landmark_planes(self.geometry, frame, landmarks) if landmarks else []
        self._put_planes(planes)
        return len(planes)

    def _put(self, name: str, box: Box) -> None:
        handle = self._handles.get(name)
        before = self._shown.get(name)
        if handle is None or before is None or before.size != box.size:
            if handle is not None:
                handle.remove()
            self._handles[name] = self._add_box(f"{self.prefix}/{name}", box, wxyz=box.rotation)
        else:
            if before.centre != box.centre:
                handle.position = box.centre
            if before.rotation != box.rotation:
                handle.wxyz = box.rotation
            if before.colour != box.colour:
                handle.color = box.colour
        self._shown[name] = box

    def _add_box(self, path: str, box: Box, **options):
        """A new box in the scene at ``path``, with ``box``'s colour, size and centre."""
        return self.scene.add_box(
            path, color=box.colour, dimensions=box.size, position=box.centre, **options
        )

    def _put_planes(self, planes: list[Box]) -> None:
        for index, box in enumerate(planes):
            if index == len(self._planes):
                self._planes.append(None)
                self._plane_boxes.append(None)
            before = self._plane_boxes[index]
            if before == box:
                continue
            handle = self._planes[index]
            if handle is not None and before is not None and before.size == box.size:
                handle.position = box.centre
                if before.colour != box.colour:
                    handle.color = box.colour
            else:
                if handle is not None:
                    handle.remove()
                self._planes[index] = self._add_box(
                    f"{self.prefix}/landmarks/{index}",
                    box,
                    opacity=LANDMARK_OPACITY,
                    cast_shadow=False,
                    receive_shadow=False,
                )
            self._plane_boxes[index] = box
        for index in range(len(planes), len(self._planes)):
            if self._plane_boxes[index] is not None:
                self._planes[index].remove()
                self._planes[index] = None
                self._plane_boxes[index] = None
