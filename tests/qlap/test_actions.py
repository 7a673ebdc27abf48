"""Actions qa(v, q): names, status, success rates, restriction 2 (§6)."""

import math

from qlap.actions import (
    BANG_ACTION,
    CLOSED,
    FULL,
    OPEN,
    Action,
    action_name,
    hand_block_actions,
    is_hand_block_action,
)
from qlap.events import Event
from qlap.params import Params


def test_names_of_points_intervals_and_infinities():
    assert action_name(Event("bang", 1.0, 1.0)) == BANG_ACTION == "qa(bang, 1)"
    assert action_name(Event("u_x", 0.0, math.inf)) == "qa(u_x, (0, +∞))"
    assert action_name(Event("x_rl", 0.02, math.inf)) == "qa(x_rl, (0.02, +∞))"
    assert action_name(Event("h_x'", -math.inf, 0.0)) == "qa(h_x', (-∞, 0))"
    assert action_name(Event("e_t", -0.6412345, 1.5)) == "qa(e_t, (-0.6412, 1.5))"


def test_hand_block_actions_are_goals_on_x_rl_x_lr_y_tb():
    names = [
        "qa(x_rl, (0.02, +∞))",
        "qa(y_tb, (-∞, 0.5))",
        "qa(h_x', (0, +∞))",
        "qa(x_lr', (0, +∞))",
        "qa(bang, 1)",
        "qa(x_lr, 0.1)",
    ]
    assert hand_block_actions(names) == [
        "qa(x_lr, 0.1)",
        "qa(x_rl, (0.02, +∞))",
        "qa(y_tb, (-∞, 0.5))",
    ]
    assert is_hand_block_action("qa(x_lr', (0, +∞))", include_directions=True)
    assert not is_hand_block_action("qa(x_lr', (0, +∞))")


def test_status_open_full_closed():
    params = Params()
    action = Action(Event("h_x'", 0.0, math.inf), motor=False)
    assert action.status(params) == OPEN and action.accepts_plans(params)
    action.plans = [1, 2, 3, 4, 5]
    assert action.status(params) == FULL and not action.accepts_plans(params)
    action.success_rate = 0.75
    assert action.status(params) == CLOSED and not action.accepts_plans(params)
    assert Action(Event("u_x", 0.0, math.inf), motor=True).status(params) == CLOSED


def test_success_rate_is_exponentially_weighted_from_one_half():
    params = Params()
    action = Action(Event("h_x'", 0.0, math.inf), motor=False)
    action.record(True, params)
    assert action.success_rate == 0.5 + 0.05 * 0.5
    action.record(False, params)
    assert math.isclose(action.success_rate, 0.525 * 0.95)
    assert (action.attempts, action.successes) == (2, 1)


def test_restriction_2_needs_rate_and_attempts():
    params = Params()
    action = Action(Event("h_x'", 0.0, math.inf), motor=False)
    for _ in range(9):
        action.record(True, params)
    assert not action.reliably_achievable(params)  # 9 < min_context_count attempts
    action.record(True, params)
    assert action.reliably_achievable(params)
    for _ in range(40):
        action.record(False, params)
    assert not action.reliably_achievable(params)
    assert Action(Event("u_x", 0.0, math.inf), motor=True).reliably_achievable(params)


def test_learning_progress_is_recent_minus_earlier_success():
    action = Action(Event("h_x'", 0.0, math.inf), motor=False)
    action.outcomes.extend([0] * 20 + [1] * 20)
    assert action.learning_progress(20) == 1.0
    action.outcomes.extend([0] * 20)
    assert action.learning_progress(20) == -1.0


def test_round_trip_through_a_dict():
    params = Params()
    action = Action(Event("h_x'", 0.0, math.inf), motor=False, created_at=4000, plans=[3, 7])
    action.record(True, params)
    again = Action.from_dict(action.to_dict())
    assert again.to_dict() == action.to_dict()
    assert again.goal == action.goal
