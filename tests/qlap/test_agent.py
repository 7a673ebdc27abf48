"""The developing agent on small synthetic worlds (§6–8; the paper's Algorithm 1).

The world: a motor ``u`` moves a point ``x`` along [0, 6]; a switch ``light`` is on while the
point is past the mark at 3.  Landmark learning is switched off (its own tests live with the
model) so the action layer is tested on a fixed qualitative representation, and the learning
period and the babbling phase are scaled down.
"""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from qlap.actions import CLOSED
from qlap.agent import Agent
from qlap.events import Event
from qlap.params import Params
from qlap.protocol import VariableSpec

U_PLUS = Event("u", 0.0, math.inf)
U_MINUS = Event("u", -math.inf, 0.0)
X_UP = Event("x'", 0.0, math.inf)
X_DOWN = Event("x'", -math.inf, 0.0)
LIGHT_OFF = Event("light", 0.0, 0.0)
CLOSED_IN_THE_LINE_WORLD = ["qa(light, 0)", "qa(light, 1)", "qa(x', (-∞, 0))", "qa(x', (0, +∞))"]
"""The actions the grown agent (seed 5, 20 000 steps) has closed."""

FAST = replace(
    Params(),
    learning_period=500,
    babble_only_steps=3000,
    min_landmark_gain=10.0,  # no context landmarks
    min_landmark_crossings=10**9,  # no event landmarks
)


class Line:
    """A motor moves a point; a switch lights while the point is past a mark."""

    variables = (
        VariableSpec("u", "motor", -1.0, 1.0),
        VariableSpec("x", "continuous", 0.0, 6.0),
        VariableSpec("light", "nominal", 0.0, 1.0, (0.0, 1.0)),
    )

    def __init__(self, speed: float = 0.3, mark: float = 3.0, end: float = 6.0):
        self.end = end
        self.speed, self.mark = speed, mark
        self.x, self.u = 2.0, 0.0

    def reset(self, seed=None):
        self.x, self.u = 2.0, 0.0
        return self._read()

    def step(self, motors):
        self.u = float(motors["u"])
        self.x = min(self.end, max(0.0, self.x + self.speed * self.u))
        return self._read()

    def reveal(self, names):
        pass

    def _read(self):
        return {"u": self.u, "x": self.x, "light": float(self.x > self.mark)}


def live(agent: Agent, world: Line, steps: int, reading=None):
    reading = world.reset() if reading is None else reading
    for _ in range(steps):
        reading = world.step(agent.step(reading))
    return reading


@pytest.fixture(scope="module")
def grown():
    """One agent after 20 000 steps in the line world (shared: the run takes a few seconds)."""
    agent = Agent(Line.variables, FAST, seed=5)
    snapshots = []
    world = Line()
    reading = world.reset()
    for _ in range(40):
        reading = live(agent, world, 500, reading)
        snapshots.append(agent.snapshot())
    return agent, snapshots


def test_motor_babbling_only_during_the_first_phase():
    agent = Agent(Line.variables, FAST, seed=3)
    live(agent, Line(), 3000)
    snapshot = agent.snapshot()
    assert snapshot["calls"]["total"] == {}
    assert snapshot["babbles"]["total"] > 3000 // 20


def test_learns_motor_to_direction_dbn_turns_it_into_a_plan_and_closes_it(grown):
    agent, _ = grown
    up = agent.action("qa(x', (0, +∞))")
    assert up is not None and up.status(agent.params) == CLOSED
    [plan_id] = up.plans
    dbn = agent.model.dbns[plan_id]
    assert (dbn.antecedent, dbn.consequent) == (U_PLUS, X_UP)
    assert dbn.brel > 0.9 and up.success_rate > 0.85 and up.attempts > 100


def test_learns_the_light_action_and_reuses_the_first_level_as_subaction(grown):
    agent, _ = grown
    off = agent.action("qa(light, 0)")
    assert off is not None and off.successes >= 5
    assert off.status(agent.params) == CLOSED
    # counted on its own trials from the start, the motor DBN with the light's own value in
    # its context is reliable first and closes the action: the two-level plan through x'→−
    # is deleted with the other DBNs predicting light→0 (§7 (a)) before it becomes a plan
    antecedents = {agent.plans[p].antecedent for p in off.plans}
    assert antecedents == {U_MINUS}
    calls = agent.counters.total["qa(x', (-∞, 0))"]
    assert calls["subaction"] > 0 and calls["exploration"] > 0


def test_a_closed_action_keeps_only_its_plans_among_dbns_predicting_its_event(grown):
    agent, _ = grown
    closed = [a for a in agent.actions.values() if not a.motor and a.status(agent.params) == CLOSED]
    assert sorted(a.name for a in closed) == CLOSED_IN_THE_LINE_WORLD
    for action in closed:
        predicting = [d.id for d in agent.model.dbns.values() if d.consequent == action.goal]
        assert sorted(predicting) == sorted(action.plans)


def test_dbns_that_never_become_plans_are_deleted_after_the_deadline():
    params = replace(FAST, dbn_plan_deadline=3000)
    agent = Agent(Line.variables, params, seed=1)
    live(agent, Line(), 12_000)
    assert agent.deletions["stale"] == 3
    # what is left: two DBNs, both plans (none young enough to be waiting for its chance)
    kept = [(d.id in agent.plans, agent.t - d.created_at < 3000) for d in agent.model.dbns.values()]
    assert kept == [(True, False), (True, False)]


def _stale_pairs_created_again(**variant):
    """(pairs deleted as stale, of them created again) in the line world, deadline 3 000."""
    agent = Agent(Line.variables, replace(FAST, dbn_plan_deadline=3000, **variant), seed=1)
    stale, again = set(), set()
    model = agent.model
    remove, create = model.remove_dbn, model.create_dbn

    def removed(dbn_id, retire=False):
        dbn = model.dbns.get(dbn_id)
        if dbn is not None and dbn_id not in agent.plans and agent.t - dbn.created_at >= 3000:
            stale.add((dbn.antecedent, dbn.consequent))
        remove(dbn_id, retire)

    def created(antecedent, consequent, t):
        if (antecedent, consequent) in stale:
            again.add((antecedent, consequent))
        return create(antecedent, consequent, t)

    model.remove_dbn, model.create_dbn = removed, created
    live(agent, Line(), 12_000)
    return stale, again, set(model.retired)


def test_a_dbn_deleted_as_stale_is_not_created_again():
    stale, again, retired = _stale_pairs_created_again()
    assert len(stale) == 3 and again == set() and stale <= retired
    # without retirement (§7 read literally) nothing keeps a deleted pair out
    stale, again, retired = _stale_pairs_created_again(retire_deleted_pairs=False)
    assert len(stale) == 3 and retired == set()


def test_retired_pairs_survive_a_checkpoint(tmp_path):
    agent = Agent(Line.variables, replace(FAST, dbn_plan_deadline=3000), seed=1)
    live(agent, Line(), 12_000)
    assert len(agent.model.retired) > 1  # several, with infinite bounds: saved in order
    agent.save(tmp_path / "a")
    assert Agent.load(tmp_path / "a").model.retired == agent.model.retired


def test_snapshot_counts_are_json_ready_and_per_interval(grown):
    import json

    agent, snapshots = grown
    last = snapshots[-1]
    assert json.loads(json.dumps(last, allow_nan=False)) == last
    assert last["step"] == 20_000
    assert set(last["actions"]) == {"open", "full", "closed"}
    assert last["actions"]["closed"] >= 2 and last["motor_actions"] == 3
    name = "qa(x', (0, +∞))"
    summed = sum(s["calls"]["interval"].get(name, {}).get("exploration", 0) for s in snapshots)
    assert summed == last["calls"]["total"][name]["exploration"] > 0
    assert last["landmarks"] == {"u": [0.0], "x": []}
    assert isinstance(last["exploration_action"], str) and isinstance(last["plan_stack"], list)


def test_structure_lists_actions_plans_and_dbns(grown):
    agent, _ = grown
    structure = agent.structure()
    names = [a["name"] for a in structure["actions"]]
    assert "qa(u, (0, +∞))" in names and "qa(x', (0, +∞))" in names
    assert {p["id"] for p in structure["plans"]} == set(agent.plans)
    assert len(structure["dbns"]) == len(agent.model.dbns)


def test_save_and_load_continue_identically(tmp_path):
    agent = Agent(Line.variables, FAST, seed=5)
    world = Line()
    reading = live(agent, world, 7_250)
    agent.save(tmp_path / "agent")
    twin = Agent.load(tmp_path / "agent")
    twin_world = Line()
    twin_world.x, twin_world.u = world.x, world.u
    twin_reading = dict(reading)
    for _ in range(3_000):
        motors, twin_motors = agent.step(reading), twin.step(twin_reading)
        assert motors == twin_motors
        reading, twin_reading = world.step(motors), twin_world.step(twin_motors)
    a, b = agent.snapshot(), twin.snapshot()
    assert a == b and a["plans"] > 0
    assert agent.rng.random() == twin.rng.random()


def test_frozen_copy_acts_without_learning(grown):
    agent, _ = grown
    before = (agent.t, len(agent.model.dbns), agent.counters.total)
    frozen = agent.frozen(seed=0, task="qa(light, 0)")
    assert frozen.task == LIGHT_OFF and frozen.is_frozen
    world = Line()
    world.x = 5.0
    reading = world._read()
    rates = {g: a.success_rate for g, a in frozen.actions.items()}
    for _ in range(600):
        reading = world.step(frozen.step(reading))
    assert {g: a.success_rate for g, a in frozen.actions.items()} == rates
    assert frozen.model.pairs.to_state() == agent.model.pairs.to_state()
    assert frozen.counters.total.get("qa(light, 0)", {}).get("exploration", 0) > 0
    assert (agent.t, len(agent.model.dbns), agent.counters.total) == before


def test_same_seed_same_motors_different_seed_different_motors():
    def motors(seed):
        agent, world = Agent(Line.variables, FAST, seed=seed), Line()
        reading, out = world.reset(), []
        for _ in range(200):
            command = agent.step(reading)
            out.append(command["u"])
            reading = world.step(command)
        return np.array(out)

    assert np.array_equal(motors(2), motors(2))
    assert not np.array_equal(motors(2), motors(3))


def _deterministic_dbn(
    agent: Agent, antecedent: Event, consequent: Event, successes: int, trials: int
):
    """A DBN ⟨∅ : antecedent ⇒ consequent⟩ whose CPT holds the given counts."""
    model = agent.model
    dbn = model.create_dbn(antecedent, consequent, agent.t)
    values = np.zeros(len(model.order), dtype=np.int64)
    continuous = np.full(len(model.learnable), np.nan)
    for i in range(trials):
        dbn.record((), values, continuous, i < successes)
    return dbn


def test_iac_is_a_named_alternative_that_still_practises_actions():
    agent = Agent(Line.variables, replace(FAST, action_choice="iac"), seed=5)
    live(agent, Line(), 8000)
    explored = {n: c["exploration"] for n, c in agent.counters.total.items()}
    assert sum(explored.values()) > 50 and len(explored) >= 2


def test_evaluation_on_a_world_whose_bang_is_the_switch():
    from qlap.evaluation import evaluate

    class Switch(Line):
        variables = tuple(
            VariableSpec("bang", v.kind, v.low, v.high, v.values) if v.name == "light" else v
            for v in Line.variables
        )

        def reset(self, seed=None):
            super().reset()
            self.x = 0.0  # episodes start at the far end, three units from the mark
            return self._read()

        def _read(self):
            reading = super()._read()
            reading["bang"] = reading.pop("light")
            return reading

    agent = Agent(Switch.variables, FAST, seed=5)
    live(agent, Switch(), 20_000)
    assert agent.action("qa(bang, 1)") is not None
    result = evaluate(agent, Switch(), episodes=20, max_steps=100, seed=0)
    assert result.has_task_action and result.success_rate >= 0.8
    assert result.mean_reward > result.baseline_mean_reward + 1.0
    # the skill, not babbling: it was called in every episode, and every success was a call's
    assert len(result.task_calls) == 20 and min(result.task_calls) >= 1
    assert result.called_episodes == 20
    assert result.called_successes == round(result.success_rate * 20)
    assert agent.t == 20_000  # the agent itself did not move on


class Pinned(Line):
    """The line world with the point stuck at its end: no command moves it."""

    def step(self, motors):
        self.u = float(motors["u"])
        return self._read()


@pytest.mark.parametrize(("rest_ends_wait", "steps"), [(False, 150), (True, 11)])
def test_rest_ends_the_wait_of_a_plan_pressed_against_the_end(
    grown, tmp_path, rest_ends_wait, steps
):
    """qa(x', (0, +∞)) called with the point stuck at the end: u > 0 moves nothing. The plan
    waits out plan_timeout, or with rest_ends_wait gives up soon_window steps after it set u."""
    grown[0].save(tmp_path / "agent")
    saved = tmp_path / "agent.json"
    data = json.loads(saved.read_text())
    data["params"]["rest_ends_wait"] = data["model"]["params"]["rest_ends_wait"] = rest_ends_wait
    saved.write_text(json.dumps(data))
    agent = Agent.load(tmp_path / "agent")
    assert agent.params.rest_ends_wait is rest_ends_wait
    world = Pinned()
    world.x = 6.0
    reading = live(agent, world, 30, world.step({"u": 0.0}))  # everything at rest
    agent.calls.stack.clear()  # nothing running
    agent.exploration.babble = None
    agent.calls.call(X_UP, agent.t, agent.t + 1000, "exploration")
    lived = 0
    while agent.stack and agent.stack[0].goal == X_UP:
        reading = world.step(agent.step(reading))
        lived += 1
    assert lived == steps


def test_the_next_exploration_action_starts_as_soon_as_one_completes():
    agent = Agent(Line.variables, FAST, seed=5)
    world = Line()
    reading = live(agent, world, 4000)
    for _ in range(2000):
        reading = world.step(agent.step(reading))
        assert agent.stack != [] or agent.babble is not None


def _plan_starts(params, steps=20000, seed=5):
    """The backed-off rel (DBN.estimate) of every plan start's context value in the line world."""
    agent = Agent(Line.variables, params, seed=seed)
    seen = []
    call = agent.calls.call

    def watched(goal, t, deadline, kind):
        call(goal, t, deadline, kind)
        frame = agent.stack[-1]
        seen.append(agent.model.dbns[frame.plan_id].estimate(frame.start_state))
        antecedent = agent.plans[frame.plan_id].antecedent
        if not agent.actions[antecedent].motor:
            holding.append(agent.calls.holds(antecedent))

    holding = []
    agent.calls.call = watched  # type: ignore[method-assign]
    live(agent, Line(), steps)
    agent.holding_starts = holding
    return agent, seen


def test_probe_calls_an_action_again_and_again_beside_babbling(grown):
    from qlap.evaluation import probe

    agent, _ = grown
    world = Line()
    assert agent.action("qa(light, 1)").status(agent.params) == CLOSED

    def watch(before, after):
        return ["lit"] if after["light"] > before["light"] else []

    result = probe(agent, world, "qa(light, 1)", episodes=5, max_steps=60, seed=1, watch=watch)
    # the point starts at 2, below the mark at 3: the closed action lights it in every episode,
    # in under 30 steps on average; babbling in the same five episodes does not always
    assert result.episodes == 5 and result.reached(result.goal_steps) == 5
    assert sum(result.goal_steps) < 30 * 5 and all(c >= 1 for c in result.calls)
    assert all(labels == ("lit",) for labels in result.labels)
    assert result.reached(result.baseline_goal_steps) < 5
    data = result.to_dict()
    assert data["action"] == "qa(light, 1)" and len(data["baseline_goal_steps"]) == 5
    with pytest.raises(KeyError):
        probe(agent, world, "qa(light, 7)")


@pytest.mark.parametrize(
    ("rest_after_setup", "sub", "u_after"),
    [
        (False, Event("x", 3.0, 6.0), 0.7),  # off: the motor runs on
        (True, Event("x", 3.0, 6.0), 0.0),  # a place set up: the hand stops there
        (True, X_UP, 0.7),  # a direction set up: stopping would undo it
    ],
)
def test_a_context_subaction_that_sets_up_a_place_brings_the_motors_to_rest(
    grown, tmp_path, rest_after_setup, sub, u_after
):
    agent = _loaded_with(grown, tmp_path, rest_after_setup=rest_after_setup)
    assert agent.params.rest_after_setup is rest_after_setup
    [plan_id] = agent.action("qa(light, 1)").plans
    assert agent.plans[plan_id].antecedent != sub
    agent.calls.stack.clear()
    agent.exploration.babble = None
    agent.calls.call(Event("light", 1.0, 1.0), agent.t, agent.t + 100, "exploration")
    agent.stack[-1].pending = ((), sub, agent.t)
    agent.motors["u"] = 0.7
    agent.calls._subaction_done(True, agent.t + 5)
    assert agent.motors["u"] == u_after
    assert agent.stack[-1].pending is None and agent.stack[-1].failures == 0


def _loaded_with(grown, tmp_path, **params):
    """A copy of the grown agent with some parameters changed (its parts share them)."""
    grown[0].save(tmp_path / "agent")
    saved = tmp_path / "agent.json"
    data = json.loads(saved.read_text())
    for name, value in params.items():
        data["params"][name] = data["model"]["params"][name] = value
    saved.write_text(json.dumps(data))
    return Agent.load(tmp_path / "agent")
