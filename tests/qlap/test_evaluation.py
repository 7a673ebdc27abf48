"""The evaluation of §9: rewards, the babbling baseline, episode resets."""

import math

import pytest

from qlap.agent import Agent
from qlap.evaluation import EndWhenMoved, episode_reward, evaluate, evaluate_babbling
from qlap.params import Params
from qlap.protocol import VariableSpec


class Drop:
    """The block falls ``fall_at`` steps after each reset whatever the hand does (None: never)."""

    variables = (
        VariableSpec("u_x", "motor", -1.0, 1.0),
        VariableSpec("u_y", "motor", -1.0, 1.0),
        VariableSpec("z_f", "continuous", 0.0, 7.0),
        VariableSpec("bang", "nominal", 0.0, 1.0, (0.0, 1.0)),
    )

    def __init__(self, fall_at):
        self.fall_at = fall_at
        self.n = 0
        self.resets: list[int] = []
        self.steps = 0

    def reset(self, seed=None):
        self.resets.append(seed)
        self.n = 0
        return {"u_x": 0.0, "u_y": 0.0, "z_f": 7.0, "bang": 0.0}

    def step(self, motors):
        self.n += 1
        self.steps += 1
        fallen = self.fall_at is not None and self.n >= self.fall_at
        return {
            "u_x": motors["u_x"],
            "u_y": motors["u_y"],
            "z_f": 0.0 if fallen else 7.0,
            "bang": float(fallen),
        }

    def reveal(self, names):
        pass


def test_episode_reward_literals():
    assert episode_reward(None, 300) == pytest.approx(-3.0)
    assert episode_reward(37, 300) == pytest.approx(9.63)


def test_never_achieved_scores_minus_three():
    world = Drop(None)
    result = evaluate(Agent(Drop.variables, seed=0), world, episodes=4, max_steps=300, seed=1)
    assert result.rewards == pytest.approx((-3.0,) * 4)
    assert result.mean_reward == pytest.approx(-3.0) and result.stderr == 0.0
    assert result.success_rate == 0.0 and not result.has_task_action
    assert result.baseline_mean_reward == pytest.approx(-3.0)
    assert result.task_calls == (0, 0, 0, 0) and result.called_episodes == 0
    assert world.steps == 4 * 300  # no task action: the agent's episodes are the baseline


def test_achieved_at_step_n_scores_ten_minus_a_hundredth_of_n():
    world = Drop(37)
    result = evaluate(Agent(Drop.variables, seed=0), world, episodes=3, seed=2)
    assert result.rewards == pytest.approx((9.63, 9.63, 9.63))
    assert result.steps == (37, 37, 37) and result.success_rate == 1.0
    assert world.steps == 3 * 37  # episodes end as soon as the block reaches the floor


def test_episodes_reset_from_the_evaluations_own_seed():
    first, second, other = Drop(None), Drop(None), Drop(None)
    evaluate_babbling(first, episodes=5, max_steps=3, seed=7)
    evaluate_babbling(second, episodes=5, max_steps=3, seed=7)
    evaluate_babbling(other, episodes=5, max_steps=3, seed=8)
    assert first.resets == second.resets != other.resets
    assert len(set(first.resets)) == 5


def test_result_is_json_ready_and_reusable_as_baseline():
    import json

    world = Drop(None)
    result = evaluate(Agent(Drop.variables, seed=0), world, episodes=2, max_steps=10, seed=3)
    data = result.to_dict()
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert math.isclose(data["mean_reward"], -0.1)
    again = evaluate(
        Agent(Drop.variables, seed=0),
        world,
        episodes=2,
        max_steps=10,
        seed=3,
        baseline=result.baseline,
    )
    assert again.baseline_rewards == result.baseline_rewards
    assert world.steps == 2 * 10  # the second evaluation paid for nothing


def test_frozen_agent_does_not_learn_during_evaluation():
    agent = Agent(Drop.variables, Params(), seed=0)
    before = agent.model.to_state()[0]["pairs"]
    evaluate(agent, Drop(20), episodes=2, max_steps=50, seed=0)
    assert agent.model.to_state()[0]["pairs"] == before and agent.t == 0


class Slide(Drop):
    """The block slides 0.5 a step over steps ``slide`` (a range) after each reset; it falls at
    ``fall_at`` (None: never)."""

    variables = Drop.variables + (VariableSpec("e_r", "continuous", 0.0, 10.0),)

    def __init__(self, slide, fall_at=None):
        super().__init__(fall_at)
        self.slide = slide

    def reset(self, seed=None):
        return {**super().reset(seed), "e_r": 5.0}

    def step(self, motors):
        reading = super().step(motors)
        return {**reading, "e_r": 5.0 - 0.5 * sum(1 for n in self.slide if n <= self.n)}


def test_one_stroke_episode_ends_once_the_block_has_come_to_rest():
    end = EndWhenMoved(("e_r",), tolerance=0.02, rest_steps=10)
    # the block slides over steps 5-8 and stops: the episode ends 10 still steps later
    world = Slide(range(5, 9))
    result = evaluate_babbling(world, episodes=2, max_steps=300, seed=1, end=end)
    assert result.steps == (18, 18) and result.successes == 0
    assert result.rewards == pytest.approx((-0.18, -0.18))
    # without the rule the episodes run their 300 steps
    assert evaluate_babbling(Slide(range(5, 9)), episodes=1, seed=1).steps == (300,)
    # a block that keeps sliding until it falls is a success
    world = Slide(range(5, 40), fall_at=40)
    assert evaluate_babbling(world, episodes=1, seed=1, end=end).rewards == pytest.approx((9.6,))
    # a block never moved: the episode lasts its 300 steps
    assert evaluate_babbling(Slide(()), episodes=1, seed=1, end=end).steps == (300,)


def test_one_stroke_rule_is_reported_and_validated():
    world = Slide(range(5, 9))
    result = evaluate(
        Agent(Slide.variables, seed=0), world, episodes=1, seed=1, end=EndWhenMoved(("e_r",))
    )
    assert result.episode_end == "moved" and result.steps == (18,)
    assert (
        evaluate(Agent(Slide.variables, seed=0), Slide(()), episodes=1, seed=1).episode_end
        == "task"
    )
    with pytest.raises(ValueError, match="rest_steps must be at least 1, not 0"):
        EndWhenMoved(("e_r",), rest_steps=0)


class Logged(Drop):
    """Drop, recording every motor command it is sent."""

    def __init__(self, fall_at):
        super().__init__(fall_at)
        self.sent = []

    def step(self, motors):
        self.sent.append((motors["u_x"], motors["u_y"]))
        return super().step(motors)


def test_a_frozen_agent_whose_task_cannot_start_babbles_the_baselines_episodes():
    from qlap.evaluation import run_episodes
    from qlap.exploration import Babbler

    seeds = [11, 12, 13]
    baseline_world, agent_world = Logged(None), Logged(None)
    babbler = Babbler(["u_x", "u_y"], Params(), seed=5)
    baseline = run_episodes(babbler, babbler.begin, baseline_world, seeds, 40)
    frozen = Agent(Drop.variables, seed=0).frozen(seed=5, task=None)
    own = run_episodes(frozen.step, frozen.begin_episode, agent_world, seeds, 40)
    assert agent_world.sent == baseline_world.sent and len(agent_world.sent) == 3 * 40
    assert own.rewards == baseline.rewards
    # each episode has its own stream: the second episode alone gives the same commands
    alone = Logged(None)
    babbler.begin(12)
    for _ in range(40):
        alone.step(babbler(None))
    assert alone.sent == baseline_world.sent[40:80]
    # and another policy seed other commands
    other = Logged(None)
    run_episodes(
        Babbler(["u_x", "u_y"], Params(), seed=6).__call__, lambda s: None, other, seeds[:1], 40
    )
    assert other.sent != baseline_world.sent[:40]


def test_paired_difference_is_zero_where_the_agent_only_babbles():
    world = Drop(None)
    result = evaluate(Agent(Drop.variables, seed=0), world, episodes=3, max_steps=10, seed=3)
    assert result.paired_difference == (0.0, 0.0)
    data = result.to_dict()
    assert data["paired_difference"] == 0.0 and data["paired_stderr"] == 0.0
