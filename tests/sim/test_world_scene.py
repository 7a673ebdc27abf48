"""The scene description for the 3D view: bodies, shapes, sizes, colours, poses (xyzw)."""

from __future__ import annotations

import pytest

from sim import Body, World


def test_scene_lists_every_body_as_a_box_with_its_size() -> None:
    with World(seed=2) as world:
        world.reset()
        bodies = {body.name: body for body in world.scene()}
        assert list(bodies) == ["floor", "table", "block", "hand"]
        assert all(isinstance(b, Body) and b.shape == "box" for b in bodies.values())
        assert bodies["table"].size == (10.0, 5.0, 0.5)
        assert bodies["table"].position == (0.0, 2.5, 6.75)
        assert bodies["block"].size == (world.block_length, 1.0, 1.0)
        assert bodies["hand"].size == pytest.approx((0.8, 0.8, 0.8))
        assert all(
            len(b.rgba) == 4 and 0.0 <= min(b.rgba) <= max(b.rgba) <= 1.0 for b in bodies.values()
        )
        assert bodies["block"].orientation_xyzw == (0.0, 0.0, 0.0, 1.0)


def test_poses_follow_the_world_and_agree_with_the_scene() -> None:
    with World(seed=2) as world:
        world.reset()
        for _ in range(5):
            reading = world.step((0.6, 0.2))
        poses = world.poses()
        hand_position, hand_orientation = poses["hand"]
        assert hand_position == pytest.approx((reading["h_x"], reading["h_y"], 7.5), abs=5.0001e-4)
        assert hand_orientation == (0.0, 0.0, 0.0, 1.0)
        assert poses["block"] == world.block_pose()
        scene = {b.name: (b.position, b.orientation_xyzw) for b in world.scene()}
        assert scene == {name: (tuple(pos), tuple(q)) for name, (pos, q) in poses.items()}
        x, y, z, w = poses["block"][1]
        assert x * x + y * y + z * z + w * w == pytest.approx(1.0)


def test_scene_version_counts_block_changes() -> None:
    from .conftest import Driver  # noqa: TID252 - the fixture module of this folder

    with World(seed=3) as world:
        world.reset()
        version = world.scene_version
        driver = Driver(world)
        driver.approach("left")
        driver.push_until_bang(1.0, 0.0, max_steps=60)
        assert world.scene_version == version
        driver.command(0.0, 0.0, 1)
        assert world.scene_version == version + 1
        assert world.scene()[2].size == (world.block_length, 1.0, 1.0)
