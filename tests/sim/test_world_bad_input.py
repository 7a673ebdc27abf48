"""Bad input is clipped or refused with a clear error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import World, WorldClosedError, WorldNotResetError


@pytest.fixture
def ready() -> World:
    world = World(seed=0)
    world.reset()
    yield world
    world.close()


def test_commands_outside_the_range_are_clipped(ready: World) -> None:
    reading = ready.step({"u_x": 2.5, "u_y": -9.0})
    assert (reading["u_x"], reading["u_y"]) == (1.0, -1.0)
    reading = ready.step(np.array([-1.0000001, 0.25]))
    assert (reading["u_x"], reading["u_y"]) == (-1.0, 0.25)


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0)])
def test_nan_or_infinity_is_refused(ready: World, bad) -> None:
    with pytest.raises(ValueError, match="motor commands must be finite"):
        ready.step(bad)


@pytest.mark.parametrize("bad", [(0.5,), (0.1, 0.2, 0.3), [[0.1, 0.2]], np.zeros((2, 1))])
def test_a_wrong_shape_is_refused(ready: World, bad) -> None:
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        ready.step(bad)


@pytest.mark.parametrize("bad", [{"u_x": 0.1}, {"u_x": 0.1, "u_y": 0.2, "u_z": 0.0}])
def test_a_mapping_must_name_exactly_the_motors(ready: World, bad) -> None:
    with pytest.raises(ValueError, match="must name exactly u_x, u_y"):
        ready.step(bad)


def test_a_refused_command_leaves_the_world_unchanged(ready: World) -> None:
    before = ready.step((0.0, 0.0))
    with pytest.raises(ValueError):
        ready.step((math.nan, 0.0))
    assert ready.steps == 1
    assert ready.step((0.0, 0.0))["h_x"] == pytest.approx(before["h_x"])


def test_stepping_before_reset_is_a_clear_error() -> None:
    with World(seed=0) as world:
        with pytest.raises(WorldNotResetError, match=r"call reset\(\) before step"):
            world.step((0.0, 0.0))
        with pytest.raises(WorldNotResetError):
            world.poses()


def test_close_is_safe_twice_and_a_closed_world_refuses_to_step() -> None:
    world = World(seed=0)
    world.reset()
    world.close()
    world.close()
    with pytest.raises(WorldClosedError, match="the world is closed"):
        world.step((0.0, 0.0))
    with pytest.raises(WorldClosedError):
        world.reset()


def test_substeps_must_be_positive() -> None:
    with pytest.raises(ValueError, match="substeps must be at least 1"):
        World(substeps=0)
