"""A new DBN's trials replayed from the history buffer (qlap/replay.py)."""

import math

import numpy as np

from qlap.events import Event
from qlap.model import Model
from qlap.params import Params
from qlap.protocol import VariableSpec
from qlap.replay import Replay
from tests.qlap.test_landmarks import LIGHT_ON, MOTOR_UP, THRESHOLD_SPECS, drive, threshold_world

X_HIGH = Event("x", 2.0, math.inf)
X_RISING = Event("x'", 0.0, math.inf)
PAIRS = [(MOTOR_UP, LIGHT_ON), (X_HIGH, LIGHT_ON), (X_RISING, LIGHT_ON)]


def _model(**overrides):
    model = Model(THRESHOLD_SPECS, Params(**overrides))
    model.add_landmark("x", 2.0, t=0)
    return model


def test_replayed_trials_are_the_trials_the_dbn_would_have_had():
    lived = _model()
    watching = [lived._create_dbn(e1, e2, 0) for e1, e2 in PAIRS]
    drive(lived, threshold_world(3000, seed=4))
    replayed = _model()
    drive(replayed, threshold_world(3000, seed=4))
    replay = Replay.of(replayed)
    for (e1, e2), original in zip(PAIRS, watching, strict=True):
        dbn = replayed._create_dbn(e1, e2, 3001)
        recorded = replay.seed(replayed, dbn)
        assert recorded == original.total_trials > 100
        assert dbn.table() == original.table()
        assert np.array_equal(dbn.candidate_counts(), original.candidate_counts())
        values, labels = dbn.filled_samples()
        old_values, old_labels = original.filled_samples()
        assert np.array_equal(labels, old_labels)
        assert np.allclose(values, old_values, equal_nan=True)
    # the motor DBN: the light follows u > 0 only where x > 2, about half the time
    assert watching[0].table()[()][1] == 150
    assert 0.3 < watching[0].rel(()) < 0.7


def test_replay_counts_the_cause_ending_as_its_effect_when_asked():
    lived = _model(count_cause_end_effects=True)
    original = lived._create_dbn(X_HIGH, LIGHT_ON, 0)
    drive(lived, threshold_world(3000, seed=4))
    replayed = _model(count_cause_end_effects=True)
    drive(replayed, threshold_world(3000, seed=4))
    dbn = replayed._create_dbn(X_HIGH, LIGHT_ON, 3001)
    Replay.of(replayed).seed(replayed, dbn)
    assert dbn.table() == original.table()


def test_learn_dbns_seeds_new_dbns_only_with_replay_history():
    tables = {}
    for replay in (False, True):
        model = _model(replay_history=replay)
        drive(model, threshold_world(2000, seed=0))
        model.learn_dbns(2000)
        dbn = model.dbn_for(MOTOR_UP, LIGHT_ON)
        tables[replay] = dbn.table()
    assert tables[False] == {}
    successes, trials = tables[True][()]
    assert trials == 100 and 0.3 < successes / trials < 0.7


def test_a_wrong_context_is_dropped_and_grown_again_from_the_history():
    """With one context slot taken by a useless variable, "motor up ⇒ light on" cannot become
    reliable; context_refit_trials drops it and, replayed from the buffer, x takes the slot."""
    contexts = {}
    for refit in (0, 50):
        model = _model(max_context_size=1, context_refit_trials=refit, replay_history=True)
        dbn = model._create_dbn(MOTOR_UP, LIGHT_ON, 0)
        dbn.context = ("light",)  # the light's value when the motor turns on: no help
        drive(model, threshold_world(3000, seed=4))
        assert not dbn.sufficiently_deterministic and dbn.recorded == 150
        model.grow_contexts(3000)
        contexts[refit] = (dbn.context, dbn.sufficiently_deterministic)
    assert contexts[0] == (("light",), False)
    assert contexts[50] == (("x",), True)


# A 40-step cycle: u turns positive at 0 (the lamp lights at 3, its effect), a ball is in the
# air at 20-24 whatever u does and bangs at 25.
CHUTE_SPECS = [
    VariableSpec("u", "motor", -1, 1),
    VariableSpec("lamp", "nominal", 0, 1, (0.0, 1.0)),
    VariableSpec("air", "nominal", 0, 1, (0.0, 1.0)),
    VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0)),
]
U_UP = Event("u", 0.0, math.inf)
IN_AIR, BANG, LAMP = Event("air", 1.0, 1.0), Event("bang", 1.0, 1.0), Event("lamp", 1.0, 1.0)


def chute(cycles, model=None):
    """The chute's readings and commands fed to ``model`` (a new one by default)."""
    model = Model(CHUTE_SPECS, Params()) if model is None else model
    for t in range(1, 40 * cycles + 1):
        phase = (t + 29) % 40  # from phase 30: u's first onset is seen
        model.sense(
            t,
            {
                "lamp": float(phase == 3),
                "air": float(20 <= phase <= 24),
                "bang": float(phase == 25),
            },
        )
        model.act(t, {"u": 0.5 if phase in (0, 1) else 0.0})
    return model


def with_context(model, dbn, name):
    from qlap.contexts import ContextChoice

    dbn.add_context(name, ContextChoice(model.column[name], 0.0, 0.0, 0.0))
    return dbn


def test_spontaneous_rate_is_how_often_the_effect_comes_without_the_cause_nearby():
    model = chute(50)
    replay = Replay.of(model)
    # in the air (phases 20-24, none within 10 steps of u's onset at 0) the bang follows
    # soon every time: the ball falls whatever the hand does
    falling = with_context(model, model._create_dbn(U_UP, BANG, 2000), "air")
    assert replay.spontaneous_rate(model, falling, (1,), 10) == (251 / 252, 250)
    # on the ground, away from u's onsets (phases 11-19 and 25-29), the bang is soon after
    # phases 15-19 only: 5 of 14
    assert replay.spontaneous_rate(model, falling, (0,), 10) == (251 / 702, 700)
    # the ball is never in the air while the lamp is lit: no rows, rate 1/2
    both = with_context(
        model, with_context(model, model._create_dbn(U_UP, BANG, 2000), "air"), "lamp"
    )
    assert replay.spontaneous_rate(model, both, (1, 1), 10) == (0.5, 0)
    # the lamp never lights without u's onset 3 steps before it
    lamp = model._create_dbn(U_UP, LAMP, 2000)
    assert replay.spontaneous_rate(model, lamp, (), 10) == (1 / 952, 950)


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
