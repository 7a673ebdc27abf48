"""Landmarks: context cuts, event landmarks, and what a new landmark does (§5)."""

import math

import numpy as np
import pytest

from qlap.crossings import (
    Crossings,
    EventTest,
    best_event_landmark,
    coincidence,
    explained_occurrences,
    kl_evidence,
    soon_indicator,
)
from qlap.cuts import best_context_cut
from qlap.events import Event
from qlap.history import History
from qlap.landmarks import far_enough
from qlap.model import Model
from qlap.params import Params
from qlap.protocol import VariableSpec

MOTOR_UP = Event("u", 0.0, math.inf)
LIGHT_ON = Event("light", 1.0, 1.0)
SWITCH = (0.0, 1.0)


def threshold_world(steps, seed, threshold=2.0):
    """A reading ``x`` held for stretches; the light follows the motor only when x > 2."""
    rng = np.random.default_rng(seed)
    u, x, light = -0.5, 0.0, 0.0
    pending = {}
    for t in range(1, steps + 1):
        if t % 7 == 0:
            x = float(rng.uniform(0.0, 4.0))
        if t % 10 == 0:
            u = float(rng.uniform(0.1, 1.0) * (1 if u < 0 else -1))
            pending[t + 2] = 1.0 if (u > 0 and x > threshold) else 0.0
        light = pending.pop(t, light)
        yield {"x": x, "light": light}, {"u": u}


THRESHOLD_SPECS = [
    VariableSpec("u", "motor", -1, 1),
    VariableSpec("x", "continuous", 0, 4),
    VariableSpec("light", "nominal", 0, 1, SWITCH),
]


def bell_world(steps, seed, mark=6.0):
    """A point ``p`` sweeping 0..10 at random speeds; a bell rings 2 steps after it passes
    ``mark`` going up."""
    rng = np.random.default_rng(seed)
    p, speed, bell = 0.0, 0.1, 0.0
    pending = {}
    for t in range(1, steps + 1):
        before = p
        p = min(10.0, max(0.0, p + speed))
        if p in (0.0, 10.0) or rng.random() < 0.02:
            speed = float(rng.uniform(0.05, 0.3)) * (-1 if speed > 0 else 1)
        if before < mark <= p:
            pending[t + 2], pending[t + 4] = 1.0, 0.0
        bell = pending.pop(t, bell)
        yield {"p": p, "bell": bell}, {}


BELL_SPECS = [VariableSpec("p", "continuous", 0, 10), VariableSpec("bell", "nominal", 0, 1, SWITCH)]


def drive(model, stream, start=1):
    for t, (reading, motors) in enumerate(stream, start=start):
        model.sense(t, reading)
        model.act(t, motors)
    return model


def test_success_above_two_gives_a_context_landmark_near_two():
    model = drive(Model(THRESHOLD_SPECS, Params()), threshold_world(2000, seed=0))
    model.discovery.learn_dbns(2000)
    assert model.dbn_for(MOTOR_UP, LIGHT_ON) is not None
    drive(model, threshold_world(4000, seed=1), start=2001)
    change = model.landmark_learning.learn_landmarks(6000)
    assert [name for name, _ in change.added] == ["x"]
    assert change.added[0][1] == pytest.approx(2.0, abs=0.1)
    assert change.cuts[0].mechanism == "context"
    # its evidence: n · gain (bits) · ln 2 nats, from the light's DBN, to predict light→1
    (cut,) = change.cuts
    assert cut.score == pytest.approx(206.013341669769)
    assert cut.detail == "DBN#0⟨∅ : u→(0, +∞) ⇒ light→1⟩ gain 0.991 bits"
    assert cut.effect == model.events.id(LIGHT_ON)
    assert change.invalidated == {Event("x", -math.inf, math.inf)}
    assert change.variables == {"x"}


def test_crossing_that_predicts_an_event_gives_an_event_landmark():
    model = drive(Model(BELL_SPECS, Params()), bell_world(6000, seed=0))
    cuts = []
    for _ in range(5):
        cuts += model.landmark_learning.learn_landmarks(6000).cuts
    bells = [c for c in cuts if c.detail.startswith("bell→") and " up " in c.detail]
    assert [c.mechanism for c in bells] == ["event"]
    assert bells[0].value == pytest.approx(6.0, abs=0.3)
    # the walls at 0 and 10 turn p around: real distinctions too, one per period at most,
    # each where p passes on its way to the wall, before it turns (§5)
    assert sorted(round(c.value) for c in cuts) == [1, 6, 9]
    assert [(c.variable, c.detail, c.effect) for c in cuts] == [
        ("p", "bell→1 up 37 crossings, P 1.000, base 0.062", model.events.id(Event("bell", 1, 1))),
        (
            "p",
            "p'→+ down 47 crossings, P 1.000, base 0.174",
            model.events.id(Event("p'", 0, math.inf)),
        ),
        (
            "p",
            "p'→− up 40 crossings, P 1.000, base 0.174",
            model.events.id(Event("p'", -math.inf, 0)),
        ),
    ]
    assert [c.score for c in cuts] == pytest.approx(
        [103.02071636127532, 82.15554109569118, 69.91960944314143]
    )
    assert model.landmark_learning.learn_landmarks(6000).added == []  # every event is explained now


@pytest.mark.parametrize(
    ("own_context_cuts", "table"),
    [
        # read through every landmark: below 2 the light never follows, between 2 and 3 and
        # above 3 it always does
        (False, {(0,): (0, 133), (2,): (71, 71), (4,): (96, 96)}),
        # read through its own cut at 2: the new landmark is not one of its cuts
        (True, {(0,): (0, 133), (2,): (167, 167)}),
    ],
)
def test_landmark_split_deletes_dbns_on_the_interval_and_recounts_contexts_from_the_buffer(
    own_context_cuts, table
):
    model = Model(THRESHOLD_SPECS, Params(own_context_cuts=own_context_cuts))
    model.add_landmark("x", 2.0)
    drive(model, threshold_world(2000, seed=0))
    model.discovery.learn_dbns(2000)
    on_split = model.dbn_for(MOTOR_UP, Event("x'", 0.0, 0.0))
    drive(model, threshold_world(4000, seed=1), start=2001)
    model.contexts.grow_contexts(6000)
    dbn = model.dbn_for(MOTOR_UP, LIGHT_ON)
    assert dbn.context == ("x",)
    assert dbn.rel((0,)) < 0.1 < 0.9 < dbn.rel((2,))
    model.discovery.learn_dbns(6000)
    x_dbns = [
        d for d in model.dbns.values() if Event("x", 2.0, math.inf) in (d.antecedent, d.consequent)
    ]
    up_x = model.events.find(Event("x", 2.0, math.inf))
    assert up_x is not None and model.pairs.count(up_x) > 0
    change = model.add_landmark("x", 3.0)
    assert change.invalidated == {Event("x", 2.0, math.inf)}
    assert all(d.id not in model.dbns for d in x_dbns)
    assert sorted(change.removed_dbns) == sorted(d.id for d in x_dbns)
    # the DBN with x in its context keeps its buffered trials, counted again
    assert dbn.id in model.dbns
    assert dbn.cuts == ({"x": (2.0,)} if own_context_cuts else {})
    assert dbn.table() == table
    assert dbn.candidate_counts().sum() == 0
    assert model.pairs.count(up_x) == 0
    assert not any(
        model.variables[model.events[e1].variable].name == "x" or model.events[e2].variable == "x"
        for e1, e2 in model.pairs.pairs
    )
    assert on_split is None or on_split.id in model.dbns
    drive(model, threshold_world(1000, seed=2), start=6001)
    assert set(dbn.table()) <= {(0,), (2,), (4,)}
    assert dbn.total_trials > 300


def test_best_context_cut_literal():
    values = np.arange(40, dtype=float)
    labels = (values >= 20).astype(np.int8)
    cut, gain = best_context_cut(
        values, labels, brel=0.5, min_count=10, min_gain=0.05, min_reliability_gain=0.05
    )
    assert (cut, gain) == (19.5, pytest.approx(1.0))
    assert best_context_cut(values, labels, 0.5, 25, 0.05, 0.05) is None  # sides too small
    assert best_context_cut(values, labels, 0.99, 10, 0.05, 0.05) is None  # no better side
    assert best_context_cut(values, labels, 0.5, 10, 0.05, 0.05, min_evidence=40.0) is None


def test_soon_indicator_literal():
    assert soon_indicator(np.array([3]), 6, 2).tolist() == [False, True, True, False, False, False]


def test_event_landmark_on_a_ramp():
    x = np.tile(np.concatenate([np.arange(0, 10, 0.5), np.arange(10, 0, -0.5)]), 10)
    rows = len(x)
    ups = np.flatnonzero((x[:-1] < 6.0) & (x[1:] >= 6.0)) + 1
    soon = soon_indicator(ups + 2, rows, 10)
    crossings = Crossings.of(x, rows - 10)
    test = EventTest(0.1, 3.0, 5, 0.0)
    found = best_event_landmark(crossings, soon, np.array([1.0, 6.0, 7.0]), 0.05, test)
    assert (found.value, found.direction, found.crossings) == (6.0, "up", 10)


def test_explained_occurrences_and_evidence():
    explained = explained_occurrences(np.array([5, 20]), [np.array([3])], 10)
    assert explained.tolist() == [True, False]
    assert kl_evidence(np.array([5]), np.array([10]), 0.5)[0] == 0.0
    assert kl_evidence(np.array([10]), np.array([10]), 0.5)[0] == pytest.approx(
        10 * math.log(2), rel=1e-6
    )


def test_far_enough():
    assert far_enough(1.0, [0.0, 3.0], 0.5)
    assert not far_enough(1.0, [0.7], 0.5)


def test_history_ring_buffer_is_bounded_and_in_time_order():
    history = History(4, ["a"])
    for t in range(1, 8):
        history.append(t, [float(t)], [t % 2])
    first, rows = history.chronological()
    assert (first, rows[:, 0].tolist()) == (4, [4.0, 5.0, 6.0, 7.0])
    assert {e: times.tolist() for e, times in history.occurrences().items()} == {
        0: [4, 6],
        1: [5, 7],
    }
    assert len(history.events) == 4


def test_coincidence_counts_crossings_in_the_effects_step_apart_from_those_before_it():
    x = np.array([-1.0, -0.5, 0.0, 0.5, 1.0, 0.5, 0.0, -0.5])
    # the effect at row 2 (x reaches 0 there) and at row 7 (x falls below 0)
    effect = np.array([2, 7])
    # 0.0 is crossed at rows 2 (up) and 7 (down): both in the effect's own step
    assert coincidence(x, 0.0, effect, 3) == (2, 0)
    # -0.5 is crossed at row 1 (up), one step before the effect (and reached, not crossed,
    # at row 7)
    assert coincidence(x, -0.5, effect, 3) == (0, 1)
    # a break at row 2 (a new object's reading) hides the crossing that ends there
    breaks = np.zeros(len(x), dtype=bool)
    breaks[2] = True
    assert coincidence(x, 0.0, effect, 3, breaks) == (1, 0)


def test_an_event_landmark_takes_the_level_crossed_first_among_near_ties():
    # a point sweeps up 0..9.5 and down; the event follows 4 steps after it passes 6 going up:
    # every level from 4.5 to 6 precedes the event within the window on every sweep
    x = np.tile(np.concatenate([np.arange(0, 10, 0.5), np.arange(10, 0, -0.5)]), 10)
    rows = len(x)
    ups = np.flatnonzero((x[:-1] < 6.0) & (x[1:] >= 6.0)) + 1
    soon = soon_indicator(ups + 4, rows, 10)
    crossings = Crossings.of(x, rows - 10)
    test = EventTest(0.1, 3.0, 5, 0.0)
    candidates = np.array([4.5, 5.0, 5.5, 6.0, 7.0])
    latest = best_event_landmark(crossings, soon, candidates, 0.05, test)
    first = best_event_landmark(crossings, soon, candidates, 0.05, test, earliest=True)
    assert (latest.value, latest.direction) == (4.5, "up")  # argmax: the first of the ties
    assert (first.value, first.direction, first.crossings) == (4.5, "up", 10)
    # going down, the highest level of the near-ties is crossed first
    downs = np.flatnonzero((x[:-1] >= 3.0) & (x[1:] < 3.0)) + 1
    soon_down = soon_indicator(downs + 4, rows, 10)
    levels = np.array([2.0, 3.0, 3.5, 4.0, 8.0])
    found = best_event_landmark(crossings, soon_down, levels, 0.05, test, earliest=True)
    assert (found.value, found.direction) == (4.0, "down")


def test_the_history_keeps_its_occurrence_table_until_the_next_step():
    history = History(4, ["a"])
    history.append(1, [1.0], [7])
    table = history.occurrences()
    assert history.occurrences() is table
    history.append(2, [2.0], [7])
    assert history.occurrences()[7].tolist() == [1, 2]


# --- small rules of landmark learning, one literal each ------------------------------------------


def test_a_landmark_exactly_the_separation_away_is_far_enough():
    assert far_enough(1.0, [0.5], 0.5) and not far_enough(0.99, [0.5], 0.5)


def test_the_base_rate_counts_the_usable_rows_or_those_marked():
    from qlap.landmarks import _rate

    soon = np.array([1, 0, 1, 1, 0], dtype=bool)
    assert _rate(soon, 4, None) == 0.75
    assert _rate(soon, 4, np.array([True, False, False, True, True])) == 1.0
    assert _rate(soon, 4, np.zeros(5, dtype=bool)) == 0.0


def _stepped(readings: list[float], replaced_at: int | None = None) -> Model:
    specs = [VariableSpec("u", "motor", -1, 1), VariableSpec("x", "continuous", 0, 4, (), True)]
    model = Model(specs, Params())
    for t, x in enumerate(readings, start=1):
        model.sense(t, {"x": x, **({"replaced": 1.0} if t == replaced_at else {})})
        model.act(t, {"u": 0.0})
    return model


def test_a_magnitude_s_step_is_the_95th_percentile_of_its_moves():
    model = _stepped([0.0, 0.1, 0.3, 0.3, 0.6, 0.6])  # moves 0.1, 0.2, 0.3 (and two stills)
    assert model.landmark_learning.step("x") == pytest.approx(0.29)
    assert model.landmark_learning.step("u") == 0.0  # a motor: no step
    assert _stepped([0.0]).landmark_learning.step("x") == 0.0  # no move yet
    # a new block's jump (a replacement) is no move of the block
    jumped = _stepped([0.0, 0.1, 3.5, 3.6], replaced_at=3)
    assert jumped.landmark_learning.step("x") == pytest.approx(0.1)


def _light_world(lead: int, cycles: int = 30):
    """x jumps 0 → 2 ``lead`` steps before the light goes on (0: in the same step), and back."""
    for _ in range(cycles):
        for k in range(20):
            x = 2.0 if 10 - lead <= k < 15 - lead else 0.0
            yield {"x": x, "light": 1.0 if 10 <= k < 15 else 0.0}, {"u": 0.0}


def test_a_landmark_crossed_in_the_effect_s_own_step_is_a_symptom():
    specs = [*THRESHOLD_SPECS]
    same = drive(Model(specs, Params()), _light_world(lead=0))
    before = drive(Model(specs, Params()), _light_world(lead=3))
    for model, symptom in ((same, True), (before, False)):
        learning, light_on = model.landmark_learning, model.events.id(LIGHT_ON)
        assert learning.symptom("x", 1.0, light_on) is symptom
        assert learning.symptom("x", 1.0, None) is False  # no effect named
        assert learning.symptom("light", 0.5, light_on) is False  # no magnitude
    assert same.landmark_learning.symptom("x", 1.0, same.events.id(MOTOR_UP)) is False  # never


def jump_world(steps, seed):
    """``p`` drifts near 1; every 50 steps a new object arrives with ``p`` near 8 (its reading
    jumps past 6) and the bell rings 2 steps later; 25 steps on it is replaced by one near 1."""
    rng = np.random.default_rng(seed)
    p, bell, pending = 1.0, 0.0, {}
    for t in range(1, steps + 1):
        replaced = t % 25 == 0
        if t % 50 == 0:
            p = float(rng.uniform(7.0, 9.0))
            pending[t + 2], pending[t + 4] = 1.0, 0.0
        elif t % 50 == 25:
            p = float(rng.uniform(0.5, 1.5))
        else:
            p = min(10.0, max(0.0, p + float(rng.uniform(-0.05, 0.05))))
        bell = pending.pop(t, bell)
        yield {"p": p, "bell": bell, **({"replaced": 1.0} if replaced else {})}, {}


def test_a_new_object_s_jump_is_no_crossing_an_event_landmark_learns_from():
    def bell_cuts(replaceable: bool) -> list[str]:
        specs = [VariableSpec("p", "continuous", 0, 10, (), replaceable), BELL_SPECS[1]]
        model = drive(Model(specs, Params()), jump_world(6000, seed=0))
        cuts = model.landmark_learning.learn_landmarks(6000).cuts
        return [f"{c.variable}: {c.detail.split(' crossings')[0]}" for c in cuts]

    assert bell_cuts(replaceable=False) == ["p: bell→0 up 122"]  # the jumps taken for crossings
    assert bell_cuts(replaceable=True) == []  # the same readings: replacements, no crossings
