"""Plans as options: Q initialisation, ε-greedy choice, SMDP updates, plan choice (§6)."""

import math

import numpy as np

from qlap.events import Event
from qlap.options import Plan, PlanFrame, choose_plan, value_estimate
from qlap.params import Params

U_PLUS = Event("u_x", 0.0, math.inf)
H_PLUS = Event("h_x'", 0.0, math.inf)
Y_LOW = Event("y", -math.inf, 1.0)


def _plan() -> Plan:
    return Plan(dbn_id=7, goal=H_PLUS, antecedent=U_PLUS, context=("y",))


def test_q_starts_at_ten_times_reliability_for_the_antecedent_only():
    plan = _plan()
    assert plan.values((0,), 0.8) == {U_PLUS: 8.0}
    assert plan.values((0,), 0.1) == {U_PLUS: 8.0}  # initialised once


def test_greedy_choice_takes_the_best_and_epsilon_explores():
    plan = _plan()
    rng = np.random.default_rng(0)
    choices = [plan.choose((0,), 0.9, [Y_LOW, U_PLUS], 0.0, rng) for _ in range(20)]
    assert set(choices) == {U_PLUS}
    choices = [plan.choose((1,), 0.9, [Y_LOW, U_PLUS], 1.0, rng) for _ in range(200)]
    assert 60 < choices.count(Y_LOW) < 140


def test_smdp_update_terminal_and_bootstrapped():
    params = Params()
    plan = _plan()
    plan.values((0,), 0.5)  # Q(0, antecedent) = 5
    plan.update((0,), U_PLUS, reward=10.0 - 0.03, duration=3, next_values=None, params=params)
    assert math.isclose(plan.q[(0,)][U_PLUS], 5.0 + 0.1 * (9.97 - 5.0))
    plan.update((1,), Y_LOW, reward=-0.02, duration=2, next_values={U_PLUS: 4.0}, params=params)
    assert math.isclose(plan.q[(1,)][Y_LOW], 0.1 * (-0.02 + 0.95**2 * 4.0))


def test_reset_forgets_the_table():
    plan = _plan()
    plan.values((0,), 0.5)
    plan.reset(("y", "h_x"))
    assert plan.q == {} and plan.context == ("y", "h_x") and plan.cuts == {}
    plan.values((0, 1), 0.5)
    plan.reset(("y", "h_x"), {"y": (1.0,)})  # the states' cells are the DBN's own cuts
    assert plan.q == {} and plan.cuts == {"y": (1.0,)}
    copy = Plan.from_dict(plan.to_dict())
    assert copy.cuts == {"y": (1.0,)} and copy.context == ("y", "h_x")


def test_plan_choice_is_proportional_to_success_plus_floor():
    good, bad = _plan(), Plan(8, H_PLUS, U_PLUS, ())
    good.success_rate, bad.success_rate = 0.99, 0.0
    rng = np.random.default_rng(1)
    picks = [choose_plan([good, bad], 0.01, rng).dbn_id for _ in range(2000)]
    assert picks.count(8) < 50  # expected 0.01 of 2000 = 20


def test_plan_choice_by_estimates_from_here_overrides_the_overall_record():
    good, bad = _plan(), Plan(8, H_PLUS, U_PLUS, ())
    good.success_rate, bad.success_rate = 0.99, 0.0
    rng = np.random.default_rng(1)
    # from the current state the overall-good plan cannot work, the other can
    picks = [choose_plan([good, bad], 0.01, rng, [0.0, 0.9]).dbn_id for _ in range(2000)]
    assert picks.count(7) < 50  # expected 0.01 / 0.92 of 2000 = 22


def test_value_estimate_is_the_best_q_over_the_goal_reward_within_0_and_1():
    assert value_estimate({U_PLUS: 7.5, Y_LOW: 2.0}, 10.0) == 0.75
    assert value_estimate({U_PLUS: -0.3}, 10.0) == 0.0
    assert value_estimate({U_PLUS: 12.0}, 10.0) == 1.0
    assert value_estimate({}, 10.0) == 0.0


def test_peek_gives_the_first_visit_row_without_storing_it():
    plan = _plan()
    assert plan.peek((3,), 0.4) == {U_PLUS: 4.0}
    assert plan.peek((3,), 0.4, lambda: {U_PLUS: 1.0, Y_LOW: 2.0}) == {U_PLUS: 1.0, Y_LOW: 2.0}
    assert (3,) not in plan.q
    plan.values((3,), 0.4)
    assert plan.peek((3,), 0.9) is plan.q[(3,)]


def test_wait_ends_k_steps_after_the_antecedent_stops_holding():
    params = Params()
    frame = PlanFrame(H_PLUS, 7, started=100, deadline=250)
    frame.start_waiting(100)
    assert not frame.wait_over(101, True, params)
    assert not frame.wait_over(102, False, params)  # lost at 102
    assert not frame.wait_over(111, False, params)
    assert frame.wait_over(112, False, params)  # 10 = soon_window steps later


def test_wait_is_capped_at_max_wait():
    params = Params()
    frame = PlanFrame(H_PLUS, 7, started=0, deadline=1000)
    frame.start_waiting(0)
    assert not frame.wait_over(149, True, params)
    assert frame.wait_over(150, True, params)


def test_round_trips():
    plan = _plan()
    plan.values((0,), 0.5)
    plan.update((1,), Y_LOW, -0.02, 2, {U_PLUS: 4.0}, Params())
    assert Plan.from_dict(plan.to_dict()).to_dict() == plan.to_dict()
    frame = PlanFrame(H_PLUS, 7, 3, 153, True, ((1,), Y_LOW, 5), None, None, 1)
    assert PlanFrame.from_dict(frame.to_dict()) == frame


def test_plan_record_by_starting_state_and_never_reliable():
    params = Params()
    plan = _plan()
    for _ in range(18):
        plan.record(False, params, (0,))
    assert not plan.never_reliable(10, 0.05)  # 1/20 is not below 0.05
    plan.record(False, params, (0,))
    assert plan.never_reliable(10, 0.05)  # 1/21 is
    plan.record(True, params, (1,))
    # state (1,) has too few attempts to count, but 1 of 20 over the plan's life is 2/22
    assert not plan.never_reliable(10, 0.05)
    assert plan.record_by_state == {(0,): [0, 19], (1,): [1, 1]}
    assert Plan.from_dict(plan.to_dict()).record_by_state == plan.record_by_state
    plan.reset(("y",))
    assert plan.record_by_state == {}


def test_a_plan_that_works_elsewhere_is_not_never_reliable_on_one_value():
    params = Params()
    plan = _plan()
    for _ in range(30):
        plan.record(True, params, (1,))
    plan.reset(("y",))  # a new context: the record by value starts over
    for _ in range(22):
        plan.record(False, params, (0,))  # 0 of 22 where it cannot work (a reach limit)
    assert plan.record_by_state == {(0,): [0, 22]}
    assert (plan.successes, plan.attempts) == (30, 52)
    assert not plan.never_reliable(10, 0.05)  # 31/54 over its life
    for _ in range(600):
        plan.record(False, params, (0,))
    assert plan.never_reliable(10, 0.05)  # 31/654 < 0.05
