"""The Gymnasium API over the world: registration, spaces, check_env, the task's reward."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401 - registers qlap/TableTop-v0


@pytest.mark.parametrize("hidden", [(), ("bang", "z_f")])
def test_check_env_passes(hidden) -> None:
    env = gym.make("qlap/TableTop-v0", hidden=hidden)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_spaces_follow_the_variable_names() -> None:
    env = gym.make("qlap/TableTop-v0", hidden=("bang", "z_f"))
    names = env.unwrapped.variable_names
    assert names == ("u_x", "u_y", "h_x", "h_y", "x_rl", "x_lr", "y_tb", "e_l", "e_r", "e_t")
    assert env.action_space.shape == (2,)
    assert (env.action_space.low.tolist(), env.action_space.high.tolist()) == (
        [-1.0, -1.0],
        [1.0, 1.0],
    )
    observation, info = env.reset(seed=3)
    assert observation.shape == (10,) and observation.dtype == np.float32
    assert 1.0 <= info["block_length"] <= 3.0
    observation, reward, terminated, truncated, _ = env.step(np.array([0.5, -0.25]))
    assert observation[:2].tolist() == [0.5, -0.25]
    assert observation[2] == pytest.approx(env.unwrapped.world.hand_position()[0], abs=5.1e-4)
    assert (reward, terminated, truncated) == (pytest.approx(-0.01), False, False)
    env.close()


def test_same_seed_gives_the_same_episode() -> None:
    env = gym.make("qlap/TableTop-v0")
    actions = [np.array([0.7, -0.2], dtype=np.float32)] * 30
    runs = []
    for _ in range(2):
        first, _ = env.reset(seed=12)
        runs.append([first] + [env.step(a)[0] for a in actions])
    assert all(np.array_equal(a, b) for a, b in zip(*runs, strict=True))
    env.close()


def test_episode_is_truncated_after_300_steps() -> None:
    env = gym.make("qlap/TableTop-v0")
    env.reset(seed=0)
    truncated = terminated = False
    steps = 0
    while not (truncated or terminated):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    assert (steps, truncated, terminated) == (300, True, False)
    env.close()


def test_hitting_the_block_off_the_table_ends_the_episode_with_the_reward() -> None:
    from .conftest import Driver  # noqa: TID252 - the fixture module of this folder

    env = gym.make("qlap/TableTop-v0")
    env.reset(seed=3)
    driver = Driver(env.unwrapped.world)
    driver.approach("left")
    for _ in range(60):
        _, reward, terminated, _, _ = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and reward == pytest.approx(9.99)
    env.close()
