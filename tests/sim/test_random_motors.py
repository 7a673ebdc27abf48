"""Random motor babble for driving the world (§8: held 5 to 20 steps)."""

from __future__ import annotations

from itertools import groupby, islice

import numpy as np
import pytest

from sim.random_motors import random_motors


def test_commands_are_in_range_and_held_five_to_twenty_steps() -> None:
    commands = list(islice(random_motors(np.random.default_rng(0)), 5000))
    runs = [len(list(group)) for _, group in groupby(commands)][:-1]
    assert min(runs) >= 5 and max(runs) <= 20 and len(set(runs)) == 16
    values = np.array(commands)
    assert values.min() >= -1.0 and values.max() <= 1.0
    assert values.min() < -0.95 and values.max() > 0.95


def test_the_same_seed_gives_the_same_commands() -> None:
    a = list(islice(random_motors(np.random.default_rng(3)), 100))
    b = list(islice(random_motors(np.random.default_rng(3)), 100))
    assert a == b


def test_bad_hold_steps_are_refused() -> None:
    with pytest.raises(ValueError, match="hold_steps"):
        next(random_motors(np.random.default_rng(0), hold_steps=(0, 5)))
