"""The history buffer as a table of qualitative values (qlap/replay.py)."""

import math

from qlap.events import Event
from qlap.model import Model
from qlap.params import Params
from qlap.replay import Replay
from tests.qlap.test_landmarks import THRESHOLD_SPECS, drive

X_HIGH = Event("x", 2.0, math.inf)
X_RISING = Event("x'", 0.0, math.inf)


def _model(**overrides):
    model = Model(THRESHOLD_SPECS, Params(**overrides))
    model.add_landmark("x", 2.0, t=0)
    return model


def _pulses(runs):
    """x above 2 for each run's length, then below for 5 steps; the motor idle."""
    for length in runs:
        for _ in range(length):
            yield {"x": 3.0, "light": 0.0}, {"u": 0.0}
        for _ in range(5):
            yield {"x": 1.0, "light": 0.0}, {"u": 0.0}


def test_longest_run_is_the_most_steps_in_a_row_a_value_held():
    model = drive(_model(), _pulses([3, 2, 12, 4]))
    replay = Replay.of(model)
    high = model.variables["x"].index_of(2.0, math.inf)
    low = model.variables["x"].index_of(-math.inf, 2.0)
    assert replay.longest_run(model, "x", high) == 12
    assert replay.longest_run(model, "x", low) == 5
    assert replay.longest_run(model, "x", model.variables["x"].index_of(2.0, 2.0)) == 0
    assert replay.longest_run(model, "nothing", 0) == 0
