"""Plan making and deletion on small synthetic worlds: restriction 2, reachable and persistent
contexts, and the rules of §7 (qlap/planning.py)."""

import math
from dataclasses import replace

import numpy as np

from qlap.agent import Agent
from qlap.dbn import DBN
from qlap.events import Event
from tests.qlap.test_agent import (
    FAST,
    LIGHT_OFF,
    U_PLUS,
    X_DOWN,
    X_UP,
    Line,
    _deterministic_dbn,
)


def test_restriction_2_waits_for_a_reliably_achievable_antecedent():
    agent = Agent(Line.variables, FAST, seed=0)
    light_on = Event("light", 1.0, 1.0)
    dbn = _deterministic_dbn(agent, X_UP, light_on, 18, 20)
    assert dbn.sufficiently_deterministic
    agent.planning.make_plans(0)
    assert dbn.id not in agent.plans  # qa(x', +) does not exist yet
    motor = _deterministic_dbn(agent, U_PLUS, X_UP, 19, 20)
    agent.planning.make_plans(0)
    assert motor.id in agent.plans and dbn.id not in agent.plans  # exists, never attempted
    up = agent.actions[X_UP]
    for _ in range(10):
        up.record(True, agent.params)
    agent.planning.make_plans(0)
    assert dbn.id in agent.plans and agent.action("qa(light, 1)").plans == [dbn.id]


def test_a_plan_never_reliable_is_deleted_with_its_dbn_and_what_depends_on_it():
    agent = Agent(Line.variables, FAST, seed=0)
    light_on = Event("light", 1.0, 1.0)
    motor = _deterministic_dbn(agent, U_PLUS, X_UP, 19, 20)
    agent.planning.make_plans(0)
    for _ in range(10):
        agent.actions[X_UP].record(True, agent.params)
    upper = _deterministic_dbn(agent, X_UP, light_on, 18, 20)
    agent.planning.make_plans(0)
    assert upper.id in agent.plans
    for _ in range(600):  # now qa(x', +)'s only plan stops working: rel = 20/622 < 5 %
        motor.record(
            (),
            np.zeros(len(agent.model.order), dtype=np.int64),
            np.full(len(agent.model.learnable), np.nan),
            False,
        )
    agent.actions[X_UP].success_rate = 0.2  # not closed
    agent.planning.delete(agent.t)
    assert motor.id not in agent.model.dbns and motor.id not in agent.plans
    assert X_UP not in agent.actions  # lost its last plan
    assert upper.id not in agent.plans and upper.id not in agent.model.dbns  # antecedent gone
    assert agent.deletions["unreliable"] == 1 and agent.deletions["cascade"] == 1


def test_min_plan_success_deletes_a_plan_that_rarely_succeeds_and_retires_its_pair():
    for floor, kept in ((0.0, True), (0.1, False)):
        agent = Agent(Line.variables, replace(FAST, min_plan_success=floor), seed=0)
        light_on = Event("light", 1.0, 1.0)
        good = _deterministic_dbn(agent, U_PLUS, X_UP, 19, 20)
        weak = _deterministic_dbn(agent, U_PLUS, light_on, 18, 20)  # reliable as a DBN
        agent.planning.make_plans(0)
        plan = agent.plans[weak.id]
        for i in range(40):
            plan.record(i < 2, agent.params)  # 2 of 40 as a plan: 3/42 < 0.1
        for _ in range(19):
            agent.plans[good.id].record(False, agent.params)  # 19 attempts: not judged yet
        agent.planning.delete(agent.t)
        assert (weak.id in agent.plans) is kept
        assert good.id in agent.plans
        assert agent.deletions["unreliable"] == (0 if kept else 1)
        assert ((U_PLUS, light_on) in agent.model.retired) is not kept


def test_a_closed_action_deletes_the_other_dbns_predicting_its_event():
    agent = Agent(Line.variables, FAST, seed=0)
    motor = _deterministic_dbn(agent, U_PLUS, X_UP, 19, 20)
    agent.planning.make_plans(0)
    other = _deterministic_dbn(agent, LIGHT_OFF, X_UP, 2, 20)  # predicts x'→+, not a plan
    agent.actions[X_UP].success_rate = 0.8  # closed
    agent.planning.delete(agent.t)
    assert other.id not in agent.model.dbns and motor.id in agent.model.dbns
    assert agent.deletions["closed_action"] == 1


def _dbn(model, context: tuple[str, ...], table: dict, dbn_id: int = 99) -> DBN:
    """A real DBN ``⟨context : u → (0, +∞) ⇒ light → 1⟩`` whose CPT holds, per context value,
    the (successes, trials) of ``table``, recorded as trials."""
    p = model.params
    dbn = DBN(
        dbn_id,
        U_PLUS,
        Event("light", 1.0, 1.0),
        0,
        len(model.order),
        8,
        len(model.learnable),
        p.landmark_samples,
        p.deterministic_reliability,
        p.min_context_count,
        p.max_context_size,
    )
    dbn.context = context
    values = np.zeros(len(model.order), dtype=np.int64)
    continuous = np.full(len(model.learnable), np.nan)
    for value, (successes, trials) in table.items():
        for i in range(trials):
            dbn.record(value, values, continuous, i < successes)
    assert {v: dbn.trials(v) for v in table} == {v: n for v, (_, n) in table.items()}
    return dbn


def test_a_dbn_reliable_only_while_already_moving_is_no_plan_until_that_can_be_done():
    from qlap.actions import Action
    from qlap.qualitative import DIRECTION_NEGATIVE, DIRECTION_ZERO

    agent = Agent(Line.variables, FAST, seed=0)
    moving_down = _dbn(
        agent.model, ("x'",), {(DIRECTION_NEGATIVE,): (19, 20), (DIRECTION_ZERO,): (1, 20)}
    )
    assert not agent.planning.reachable_context(moving_down)  # "x' = −" has no action yet
    agent.actions[X_DOWN] = Action(X_DOWN, motor=False)
    assert agent.planning.reachable_context(moving_down)
    at_rest = _dbn(agent.model, ("x'",), {(DIRECTION_ZERO,): (19, 20)})
    assert Agent(Line.variables, FAST, seed=0).planning.reachable_context(at_rest)
    few = _dbn(agent.model, ("x'",), {(DIRECTION_NEGATIVE,): (8, 9)})
    assert not agent.planning.reachable_context(few)  # 9 trials: below min_context_count


def test_persistent_contexts_need_a_value_that_lasts_or_can_be_brought_about():
    from qlap.actions import Action
    from tests.qlap.test_landmarks import drive
    from tests.qlap.test_replay import _pulses

    high = Event("x", 2.0, math.inf)
    for runs, lasting in (([3, 2, 12, 4] * 5, False), ([3, 2, 35, 4], True)):
        agent = Agent(Line.variables, replace(FAST, persistent_contexts=True), seed=0)
        agent.model.add_landmark("x", 2.0, t=0)
        drive(agent.model, _pulses(runs))
        index = agent.model.variables["x"].index_of(2.0, math.inf)
        while_high = _dbn(agent.model, ("x",), {(index,): (19, 20)})
        # held 12 < 30 or 35 >= 30 steps (persistent_context_steps)
        assert agent.planning.reachable_context(while_high) is lasting
        shorter = replace(agent.params, persistent_context_steps=10)
        agent.planning.params, kept = shorter, agent.params
        assert agent.planning.reachable_context(while_high)  # 12 >= 10
        agent.planning.params = kept
        plain = Agent(Line.variables, replace(FAST, persistent_contexts=False), seed=0)
        plain.model.add_landmark("x", 2.0, t=0)
        assert plain.planning.reachable_context(while_high)  # the variant off: magnitudes pass
    agent.actions[high] = Action(high, motor=False, attempts=10, success_rate=0.6)
    briefly = _dbn(agent.model, ("x",), {(index,): (19, 20)})
    agent.planning.params = replace(agent.params, persistent_context_steps=50)  # none so long...
    assert agent.planning.reachable_context(briefly)  # ...but qa(x, (2, +∞)) is reliably achievable


def test_persistent_contexts_find_plans_whose_best_context_value_does_not_last():
    from qlap.actions import Action
    from qlap.options import Plan
    from tests.qlap.test_landmarks import drive
    from tests.qlap.test_replay import _pulses

    light_on = Event("light", 1.0, 1.0)
    for runs, doomed in (([3, 2, 12, 4] * 5, [99]), ([3, 2, 35, 4], [])):
        agent = Agent(Line.variables, replace(FAST, persistent_contexts=True), seed=0)
        agent.model.add_landmark("x", 2.0, t=0)
        drive(agent.model, _pulses(runs))
        high = agent.model.variables["x"].index_of(2.0, math.inf)
        low = agent.model.variables["x"].index_of(-math.inf, 2.0)
        # its context grew after it became a plan: best while x is high, rare below
        agent.model.dbns[99] = _dbn(agent.model, ("x",), {(high,): (19, 20), (low,): (1, 20)})
        agent.plans[99] = Plan(99, light_on, U_PLUS, ("x",))
        agent.actions[light_on] = Action(light_on, motor=False, plans=[99])
        assert agent.planning.unreachable_plans() == doomed  # x high held 12 < 30 steps, or 35
