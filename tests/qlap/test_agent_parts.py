"""The agent as parts with declared state: every kind of agent (learning, frozen, transfer)
saves, loads and goes on exactly as it would have; a frozen agent shares no state with the
agent it was made from (docs/design.md, *How the agent is composed*)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from qlap.agent import Agent
from qlap.planning import DELETION_CAUSES
from tests.qlap.test_agent import FAST, LIGHT_OFF, Line, live

# the line world without its switch: revealed later (transfer)
HIDDEN = tuple(v for v in Line.variables if v.name != "light")


def _continue_both(agent: Agent, twin: Agent, world: Line, reading: dict, steps: int) -> int:
    """Step ``agent`` and ``twin`` side by side in copies of ``world``; return the steps in
    which the motors differed (0: they went on alike)."""
    twin_world = Line()
    twin_world.x, twin_world.u = world.x, world.u
    twin_reading = dict(reading)
    differed = 0
    for _ in range(steps):
        motors, twin_motors = agent.step(reading), twin.step(twin_reading)
        differed += motors != twin_motors
        reading, twin_reading = world.step(motors), twin_world.step(twin_motors)
    return differed


def _state(agent: Agent) -> tuple:
    snapshot = agent.snapshot()
    return (
        snapshot,
        agent.structure(),
        agent.is_frozen,
        agent.task,
        agent.exploration.babble_seed,
        float(agent.rng.random()),
    )


def test_a_learning_agent_saved_and_loaded_goes_on_alike(tmp_path):
    agent, world = Agent(Line.variables, FAST, seed=5), Line()
    reading = live(agent, world, 6_100)  # inside a learning period, plans made
    agent.save(tmp_path / "learning")
    twin = Agent.load(tmp_path / "learning")
    assert _continue_both(agent, twin, world, reading, 2_000) == 0
    assert _state(agent) == _state(twin)
    assert twin.t == 8_100 and not twin.is_frozen


@pytest.mark.parametrize("task", ["qa(light, 0)", None])
def test_a_frozen_agent_saved_mid_episode_and_loaded_goes_on_alike(tmp_path, task):
    learner = Agent(Line.variables, FAST, seed=5)
    world = Line()
    live(learner, world, 8_000)
    frozen = learner.frozen(seed=3, task=task)
    frozen.begin_episode(11)  # an evaluation episode: babbles come from its babbler
    reading = live(frozen, world, 37, world.reset())
    frozen.save(tmp_path / "frozen")
    twin = Agent.load(tmp_path / "frozen")
    assert twin.is_frozen and twin.exploration.episode_babbler is not None
    assert twin.task == (LIGHT_OFF if task else None)
    assert _continue_both(frozen, twin, world, reading, 1_000) == 0
    assert _state(frozen) == _state(twin)
    assert len(twin.model.dbns) == len(learner.model.dbns)  # it learned nothing
    assert twin.t == 8_000 + 37 + 1_000


def test_a_transfer_agent_saved_after_the_reveal_and_loaded_goes_on_alike(tmp_path):
    agent, world = Agent(HIDDEN, FAST, seed=5), Line()
    reading = live(agent, world, 3_000)
    assert sorted(agent.model.variables) == ["u", "x", "x'"]
    agent.reveal(Line.variables)
    reading = live(agent, world, 3_100, reading)
    agent.save(tmp_path / "transfer")
    twin = Agent.load(tmp_path / "transfer")
    assert [v.name for v in twin.variables] == ["u", "x", "light"]
    assert _continue_both(agent, twin, world, reading, 2_000) == 0
    assert _state(agent) == _state(twin)


def test_a_frozen_agent_shares_no_state_with_its_learner():
    learner = Agent(Line.variables, FAST, seed=5)
    live(learner, Line(), 6_000)
    frozen = learner.frozen(seed=0)
    parts = ("model", "planning", "exploration", "calls", "variables", "motors")
    assert [name for name in parts if getattr(frozen, name) is getattr(learner, name)] == []
    assert frozen.deletions == learner.deletions and frozen.deletions is not learner.deletions
    frozen.deletions["stale"] += 1
    assert learner.deletions["stale"] == frozen.deletions["stale"] - 1
    assert sorted(frozen.deletions) == sorted(DELETION_CAUSES)
    assert frozen.counters.total == {} and frozen.stack == []


def test_the_parts_share_the_agent_s_one_generator_and_parameters():
    params = replace(FAST, epsilon=0.25)
    agent = Agent(Line.variables, params, seed=1)
    assert agent.calls.rng is agent.rng
    assert agent.calls.planning is agent.planning and agent.calls.exploration is agent.exploration
    for part in (agent.calls, agent.planning, agent.model.discovery, agent.model.contexts):
        assert part.params is params
    assert agent.model.contexts.landmarks is agent.model.landmark_learning
