"""Babbling in the world shows the effects QLAP must find (docs/design.md, the world).

40 000 steps of random motors (held 5 to 20 steps), read in agent time: the command in the
reading at t+1 is the one the agent set at t.  Events and "soon" (k = 10) as in §1-2.
"""

from __future__ import annotations

from itertools import islice

import numpy as np
import pytest

from sim.random_motors import random_motors
from sim.variables import VARIABLE_NAMES
from sim.world import World

STEPS = 40_000
SOON = 10


@pytest.fixture(scope="module")
def babble() -> dict[str, np.ndarray]:
    with World(seed=0) as world:
        rows = [world.reset()]
        rows += [world.step(m) for m in islice(random_motors(np.random.default_rng(0)), STEPS)]
        assert 20 <= world.replacement_reasons["fell"] <= 60
    values = {name: np.array([row[name] for row in rows]) for name in VARIABLE_NAMES}
    for motor in ("u_x", "u_y"):
        values[motor] = np.append(values[motor][1:], values[motor][-1])
    return values


def _direction(v: np.ndarray) -> np.ndarray:
    change = np.diff(v, prepend=v[0])
    return np.where(np.abs(change) <= 0.01, 0.0, np.sign(change))


def _becomes(qualitative: np.ndarray, value: float) -> np.ndarray:
    event = np.zeros(len(qualitative), bool)
    event[1:] = (qualitative[1:] == value) & (qualitative[:-1] != value)
    return event


def _crosses(v: np.ndarray, landmark: float, upwards: bool) -> np.ndarray:
    event = np.zeros(len(v), bool)
    if upwards:
        event[1:] = (v[:-1] < landmark) & (v[1:] >= landmark)
    else:
        event[1:] = (v[:-1] > landmark) & (v[1:] <= landmark)
    return event


def _probabilities(cause: np.ndarray, effect: np.ndarray) -> tuple[int, float, float]:
    """n(E1), P(soon E2 | E1), P(soon E2)."""
    soon = np.zeros(len(effect), bool)
    for t in np.flatnonzero(effect):
        soon[max(0, t - SOON) : t] = True
    return int(cause.sum()), float(soon[cause].mean()), float(soon.mean())


@pytest.mark.parametrize(
    ("relation", "landmark", "upwards", "edge"),
    [("x_rl", -0.2, True, "e_r"), ("x_lr", 0.2, False, "e_l"), ("y_tb", -0.2, True, "e_t")],
)
def test_touching_the_block_makes_it_move_many_times_the_base_rate(
    babble, relation, landmark, upwards, edge
) -> None:
    """The hand coming within 0.2 of a side is followed by the block moving away: 0.12-0.14 of
    the time against a base rate of 0.012-0.014 (10x). Exactly at 0 the slippery block moves off
    in the same step as the contact, so the crossing of 0 itself is rarer before the effect."""
    cause = _crosses(babble[relation], landmark, upwards)
    count, given, base = _probabilities(cause, _becomes(_direction(babble[edge]), -1.0))
    assert count >= 100
    assert given >= 0.1 and given >= 5 * base


def test_the_block_falling_is_followed_by_bang(babble) -> None:
    cause = _becomes(_direction(babble["z_f"]), -1.0)
    count, given, base = _probabilities(cause, _becomes(babble["bang"], 1.0))
    assert count >= 10 and given >= 0.4 and base < 0.02


def test_motor_commands_move_the_hand_and_its_reach_stops_it(babble) -> None:
    count, given, base = _probabilities(
        _becomes(np.sign(babble["u_x"]), 1.0), _becomes(_direction(babble["h_x"]), 1.0)
    )
    assert count >= 500 and given >= 0.9 and base < 0.3
    count, given, _ = _probabilities(
        _crosses(babble["h_x"], 6.0 - 1e-9, True), _becomes(_direction(babble["h_x"]), 0.0)
    )
    assert count >= 50 and given >= 0.9
