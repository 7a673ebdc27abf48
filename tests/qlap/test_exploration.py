"""Exploration: babbling, action choice (random, IAC), call counters (§8)."""

import math

import numpy as np
import pytest

from qlap.actions import Action
from qlap.events import Event
from qlap.exploration import (
    CallCounters,
    UnknownActionChoice,
    choose_action,
    refresh_babble,
    start_babble,
)
from qlap.params import Params


def test_babble_commands_in_range_and_hold_5_to_20_steps():
    rng = np.random.default_rng(0)
    holds, lengths = set(), set()
    for _ in range(500):
        babble = start_babble(["u_x", "u_y"], 100, Params(), rng)
        assert set(babble.commands) == {"u_x", "u_y"}
        assert all(-1.0 <= c <= 1.0 for c in babble.commands.values())
        holds.update(h - 100 for h in babble.holds.values())
        lengths.add(babble.until - 100)
    assert holds == lengths == set(range(5, 21))


def test_each_motor_changes_on_its_own_timer_even_across_babbles():
    params, rng = Params(), np.random.default_rng(4)
    babble = start_babble(["u_x", "u_y"], 0, params, rng)
    changes = {"u_x": [], "u_y": []}
    for t in range(1, 2000):
        if t >= babble.until:
            babble = start_babble(["u_x", "u_y"], t, params, rng, previous=babble)
        before = dict(babble.commands)
        refresh_babble(babble, t, params, rng)
        for motor in changes:
            if babble.commands[motor] != before[motor]:
                changes[motor].append(t)
    both = set(changes["u_x"]) & set(changes["u_y"])
    assert len(changes["u_x"]) > 100 and len(both) < 0.15 * len(changes["u_x"])


def _actions():
    return [Action(Event("a", float(i), float(i)), motor=False) for i in range(3)]


def test_random_choice_is_uniform():
    actions = _actions()
    rng = np.random.default_rng(0)
    picks = [choose_action(actions, Params(), rng) for _ in range(3000)]
    assert all(900 < sum(p is a for p in picks) < 1100 for a in actions)


def test_iac_prefers_the_action_whose_success_rises():
    actions = _actions()
    actions[1].outcomes.extend([0] * 20 + [1] * 20)
    actions[2].outcomes.extend([1] * 20 + [0] * 20)
    params = Params(action_choice="iac")
    rng = np.random.default_rng(0)
    picks = [choose_action(actions, params, rng) for _ in range(1000)]
    assert sum(p is actions[1] for p in picks) > 960


def test_unknown_action_choice_is_a_named_error():
    message = "action_choice must be one of 'random', 'iac', not 'greedy'"
    with pytest.raises(ValueError, match=message):
        Params(action_choice="greedy")
    params = Params()
    object.__setattr__(params, "action_choice", "greedy")  # past the dataclass's own check
    with pytest.raises(UnknownActionChoice, match="'random' or 'iac'"):
        choose_action(_actions(), params, np.random.default_rng(0))


def test_counters_by_kind_in_total_and_per_interval():
    counters = CallCounters()
    counters.count("qa(bang, 1)", "exploration")
    counters.count("qa(bang, 1)", "subaction")
    counters.count("qa(bang, 1)", "subaction")
    counters.count_babble()
    interval, babbles = counters.take_interval()
    assert interval == {"qa(bang, 1)": {"exploration": 1, "subaction": 2}} and babbles == 1
    counters.count("qa(bang, 1)", "exploration")
    assert counters.take_interval() == ({"qa(bang, 1)": {"exploration": 1, "subaction": 0}}, 0)
    assert counters.total == {"qa(bang, 1)": {"exploration": 2, "subaction": 2}}
    assert counters.calls("qa(bang, 1)") == 4 and counters.calls("qa(x, 1)") == 0
    assert CallCounters.from_dict(counters.to_dict()) == counters
    assert math.isfinite(counters.babbles_total)
