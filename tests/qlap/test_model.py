"""The perception façade: sensing, acting, queries, reveal and persistence (docs/design.md)."""

import dataclasses
import io
import json
import math

import numpy as np
import pytest

from qlap.events import Event
from qlap.model import Model, ReadingError
from qlap.params import Params
from qlap.protocol import VariableSpec

SPECS = [
    VariableSpec("u", "motor", -1, 1),
    VariableSpec("x", "continuous", -10, 10),
    VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0)),
]


def pushing_world(steps, seed, start_x=0.0):
    """A motor that moves ``x``; ``bang`` rings for a step whenever x passes 5 upwards."""
    rng = np.random.default_rng(seed)
    x, before, u, hold = start_x, start_x, 0.0, 0
    for _ in range(steps):
        if hold == 0:
            u, hold = float(rng.uniform(-1, 1)), int(rng.integers(5, 21))
        hold -= 1
        yield {"x": x, "bang": 1.0 if before < 5.0 <= x else 0.0}, {"u": u}
        before, x = x, float(np.clip(x + 0.3 * u, -8, 8))


def run(model, stream, start=1, period=500):
    events = []
    for t, (reading, motors) in enumerate(stream, start=start):
        events.append([str(e) for e in model.sense(t, reading)])
        events.append([str(e) for e in model.act(t, motors)])
        if t % period == 0:
            model.discovery.learn_dbns(t)
            model.landmark_learning.learn_landmarks(t)
            model.contexts.grow_contexts(t)
    return events


def test_sense_act_value_holds_and_event_for():
    model = Model(SPECS, Params())
    model.sense(1, {"x": 1.0, "bang": 0.0})
    model.act(1, {"u": 0.5})
    assert model.sense(2, {"x": 2.0, "bang": 1.0}) == [
        Event("x'", 0.0, math.inf),
        Event("bang", 1.0, 1.0),
    ]
    assert model.act(2, {"u": -0.5}) == [Event("u", -math.inf, 0.0)]
    assert (model.value("u"), model.value("x'"), model.value("bang"), model.value("x")) == (
        0,
        2,
        1,
        0,
    )
    assert model.holds(Event("bang", 1.0, 1.0))
    assert not model.holds(Event("u", 0.0, math.inf))
    assert model.event_for("x'", 1) == Event("x'", 0.0, 0.0)
    assert model.reading("x'") == 2.0
    assert model.landmarks() == {"u": [0.0], "x": []}


def test_motor_command_realises_the_value():
    model = Model(SPECS, Params())
    rng = np.random.default_rng(0)
    commands = [model.motor_command(Event("u", 0.0, math.inf), rng) for _ in range(200)]
    assert all(0.0 < c <= 1.0 for c in commands)
    assert model.motor_command(Event("u", 0.0, 0.0), rng) == 0.0
    with pytest.raises(ValueError, match="not a motor event"):
        model.motor_command(Event("bang", 1.0, 1.0), rng)


def test_missing_reading_is_a_named_error():
    model = Model(SPECS, Params())
    with pytest.raises(ReadingError, match="no value for 'x'"):
        model.sense(1, {"bang": 0.0})
    model.sense(1, {"x": 0.0, "bang": 0.0})
    with pytest.raises(ReadingError, match="no command for motor 'u'"):
        model.act(1, {})


def test_revealed_variable_joins_without_a_spurious_event():
    model = Model(SPECS[:2], Params())
    run(model, pushing_world(600, seed=0), period=500)
    assert "bang" not in model.variables
    model.reveal([SPECS[2]])
    events = model.sense(601, {"x": 0.0, "bang": 1.0})
    assert [e for e in events if e.variable == "bang"] == []  # first sight is not an event
    assert "bang" in model.variables and model.value("bang") == 1
    model.act(601, {"u": 0.1})
    assert model.sense(602, {"x": 0.0, "bang": 0.0})[-1] == Event("bang", 0.0, 0.0)
    for dbn in model.dbns.values():
        assert dbn.candidates.shape[1] == len(model.order)


def test_babbling_learns_the_motor_dbns():
    model = Model(SPECS, Params())
    run(model, pushing_world(6000, seed=1), period=2000)
    found = {(str(d.antecedent), str(d.consequent)): d for d in model.dbns.values()}
    up = found[("u→(0, +∞)", "x'→+")]
    down = found[("u→(−∞, 0)", "x'→−")]
    assert up.sufficiently_deterministic and down.sufficiently_deterministic
    assert up.brel > 0.9 and down.brel > 0.9


@pytest.mark.parametrize(("lead", "landmark"), [(0, -3.95), (2, 4.83)])
def test_event_landmark_lead_finds_the_level_crossed_just_before_the_event(lead, landmark):
    """bang rings in the very step x passes 5: at lead 0 the candidates are values at the ring,
    crossed with it, not before it, and the landmark found predicts something else; at lead 2
    the value two steps before the ring is a candidate, and its crossing predicts the ring."""
    model = Model(SPECS, dataclasses.replace(Params(), event_landmark_lead=lead))
    for t, (reading, motors) in enumerate(pushing_world(4000, seed=1), start=1):
        model.sense(t, reading)
        model.act(t, motors)
    [(name, value)] = model.landmark_learning.learn_landmarks(4000).added
    assert (name, round(value, 2)) == ("x", landmark)


@pytest.mark.parametrize(("babbled", "added"), [(True, ["x"]), (False, [])])
def test_event_landmarks_are_learned_from_babbled_steps_only(babbled, added):
    model = Model(SPECS, Params())
    for t, (reading, motors) in enumerate(pushing_world(4000, seed=1), start=1):
        model.sense(t, reading)
        model.act(t, motors, babbled=babbled)
    change = model.landmark_learning.learn_landmarks(4000)
    assert [name for name, _ in change.added] == added
    # the level found lies before the mark that rings bang (x = 5): of the levels as good as
    # the best, the one crossed first on the way (§5.2)
    assert [round(value, 3) for _, value in change.added] == [4.828] * len(added)


def _round_trip(model):
    data, arrays = model.to_state()
    text = json.dumps(data, allow_nan=False)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    buffer.seek(0)
    with np.load(buffer, allow_pickle=False) as loaded:
        return Model.from_state(json.loads(text), {k: loaded[k] for k in loaded.files})


def _same_state(a, b):
    data_a, arrays_a = a.to_state()
    data_b, arrays_b = b.to_state()
    assert json.dumps(data_a) == json.dumps(data_b)
    assert sorted(arrays_a) == sorted(arrays_b)
    for key in arrays_a:
        np.testing.assert_array_equal(arrays_a[key], arrays_b[key], err_msg=key)


def test_saved_model_continues_exactly_as_the_original():
    original = Model(SPECS, Params(learning_period=500))
    steps = list(pushing_world(6000, seed=2))
    t = 3000
    run(original, iter(steps[:t]))
    while not original.trials.open:  # save in the middle of a trial
        run(original, iter(steps[t : t + 1]), start=t + 1)
        t += 1
    assert original.dbns and original.pairs.pending and t < 3100
    copy = _round_trip(original)
    _same_state(original, copy)
    tail = steps[t:]
    assert run(copy, iter(tail), start=t + 1) == run(original, iter(tail), start=t + 1)
    _same_state(original, copy)
    assert original.landmarks() == copy.landmarks()


def test_quiet_steps_touch_no_pair_statistics():
    model = Model(SPECS, Params())
    run(model, pushing_world(2500, seed=4), period=2000)
    assert model.dbns
    reading = {"x": model.reading("x"), "bang": 0.0}
    model.sense(2501, reading)
    model.act(2501, {"u": 0.0})
    for t in range(2502, 2520):  # let the windows and trials that are still open close
        model.sense(t, reading)
        model.act(t, {"u": 0.0})
    pairs, counts = dict(model.pairs.pairs), dict(model.pairs.occurrences)
    for t in range(2520, 2700):
        assert model.sense(t, reading) == [] and model.act(t, {"u": 0.0}) == []
    assert model.pairs.pairs == pairs and model.pairs.occurrences == counts
    assert len(model.pairs.pending) == 0
    assert len(model.history.events) <= model.params.history_steps


def test_moving_is_whether_some_direction_of_change_is_not_zero():
    model = Model(SPECS, Params())
    model.sense(1, {"x": 1.0, "bang": 0.0})
    assert not model.moving()
    model.sense(2, {"x": 2.0, "bang": 0.0})
    assert model.moving()
    model.sense(3, {"x": 2.0, "bang": 0.0})
    assert not model.moving()


def test_a_retired_pair_is_not_created_again_until_a_landmark_splits_its_event():
    from qlap.landmarks import LandmarkChange

    model = Model(SPECS, Params())
    run(model, pushing_world(6000, seed=1), period=2000)
    up = (Event("u", 0.0, math.inf), Event("x'", 0.0, math.inf))
    down = (Event("u", -math.inf, 0.0), Event("x'", -math.inf, 0.0))
    for pair in (up, down):
        model.remove_dbn(model._by_pair[pair], retire=True)
    assert model.retired == {up, down}
    copy = _round_trip(model)
    assert copy.retired == {up, down}
    for m in (model, copy):
        m.discovery.learn_dbns(6000)
        assert up not in m._by_pair and down not in m._by_pair  # they pass §3: retired
    # a landmark at 0.4 on u splits u→(0, +∞): its new events may pair again
    model.insert_landmark("u", 0.4, 6000, LandmarkChange())
    model.discovery.learn_dbns(6000)
    assert model.retired == {down}
    model.remove_dbn(min(model.dbns))
    assert model.retired == {down}  # a plain deletion retires nothing


def test_pair_blockers_name_the_rules_of_section_3_that_keep_a_pair_out():
    from qlap.discovery import (
        PAIR_CLOSED,
        PAIR_EXISTS,
        PAIR_GAIN,
        PAIR_LIFT,
        PAIR_RESTRICTION_1,
        PAIR_RETIRED,
        PAIR_SUCCESSES,
    )

    def blockers(model, closed=lambda event: False, counts_first=False):
        predicted = {d.consequent for d in model.dbns.values() if d.sufficiently_deterministic}
        found = {}
        for pair in model.pairs.candidates():
            e1, e2 = model.events[pair.antecedent], model.events[pair.consequent]
            found[(str(e1), str(e2))] = model.discovery.pair_blockers(
                pair, e1, e2, predicted, closed, counts_first
            )
        return found

    # before the first learning step, the pairs that pass are the DBNs learn_dbns creates
    model = Model(SPECS, Params())
    run(model, pushing_world(1500, seed=1), period=2000)
    passing = sorted(pair for pair, found in blockers(model).items() if not found)
    assert passing == [("u→(0, +∞)", "x'→+"), ("u→(0, +∞)", "x'→0"), ("u→(−∞, 0)", "x'→−")]
    created = model.discovery.learn_dbns(1500)
    assert sorted((str(d.antecedent), str(d.consequent)) for d in created) == passing

    model = Model(SPECS, Params())
    run(model, pushing_world(6000, seed=1), period=2000)
    found = blockers(model)
    assert found[("u→(0, +∞)", "x'→+")] == [PAIR_EXISTS]
    assert found[("x'→+", "u→(−∞, 0)")] == [PAIR_LIFT]  # 0.246 against 0.205
    assert found[("u→(−∞, 0)", "bang→1")] == [PAIR_SUCCESSES, PAIR_LIFT, PAIR_GAIN]
    # bang→1 soon before x falls back: lift 2.2, but no DBN predicts the bell
    assert found[("bang→1", "x'→−")] == [PAIR_RESTRICTION_1]
    # learn_dbns stops at the counting rules; a closed action on x'→+ blocks its pairs too
    assert blockers(model, counts_first=True)[("u→(−∞, 0)", "bang→1")] == [
        PAIR_SUCCESSES,
        PAIR_LIFT,
        PAIR_GAIN,
    ]
    up = (Event("u", 0.0, math.inf), Event("x'", 0.0, math.inf))
    model.remove_dbn(model._by_pair[up], retire=True)
    closed = blockers(model, closed=lambda event: event == up[1])
    assert closed[("u→(0, +∞)", "x'→+")] == [PAIR_RETIRED, PAIR_CLOSED]


REPLACEABLE_SPECS = [
    VariableSpec("u", "motor", -1, 1),
    VariableSpec("h", "continuous", -10, 10),
    VariableSpec("b", "continuous", -10, 10, replaceable=True),
    VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0), replaceable=True),
]


def test_a_new_object_s_readings_make_no_events_and_no_crossings():
    """A reading flagged ``replaced`` (a new block) changes the replaceable variables' values
    silently: no events, no direction of change, no landmark crossing in the history."""
    model = Model(REPLACEABLE_SPECS, Params())
    model.add_landmark("b", 0.0)
    model.sense(1, {"h": 1.0, "b": -3.0, "bang": 0.0})
    model.act(1, {"u": 0.5})
    model.sense(2, {"h": 1.5, "b": -3.0, "bang": 1.0})
    model.act(2, {"u": 0.5})
    events = model.sense(3, {"h": 2.0, "b": 4.0, "bang": 0.0, "replaced": 1.0})
    assert [str(e) for e in events] == []  # h' was already + ; b, b' and bang are silent
    assert (model.value("b"), model.value("b'"), model.value("bang")) == (2, 1, 0)
    model.act(3, {"u": 0.5})
    assert [str(e) for e in model.sense(4, {"h": 2.5, "b": 5.0, "bang": 0.0})] == ["b'→+"]
    model.act(4, {"u": 0.5})
    assert model.history.replaced_rows().tolist() == [False, False, True, False]


def test_the_same_jump_without_the_flag_is_an_event():
    model = Model(REPLACEABLE_SPECS, Params())
    model.add_landmark("b", 0.0)
    model.sense(1, {"h": 1.0, "b": -3.0, "bang": 1.0})
    model.act(1, {"u": 0.5})
    events = model.sense(2, {"h": 1.0, "b": 4.0, "bang": 0.0})
    assert sorted(str(e) for e in events) == ["b'→+", "bang→0", "b→(0, +∞)"]


def test_own_context_cuts_read_a_context_through_the_cuts_it_was_learned_with():
    """pushing_world: x has many landmarks; with own_context_cuts each DBN with x in its
    context counts its trials in the cells of its own cuts, and a landmark that is not one of
    them changes neither its cells nor its counts (without the variant its cells shift)."""
    from qlap.landmarks import LandmarkChange

    model = Model(SPECS, Params(own_context_cuts=True))
    run(model, pushing_world(12000, seed=1), period=2000)
    grown = [d for d in model.dbns.values() if d.context == ("x",)]
    assert len(grown) == 10 and len(model.variables["x"].landmarks) == 6
    for dbn in grown:
        cuts = dbn.cuts["x"]
        assert 1 <= len(cuts) <= 3 and set(cuts) <= set(model.variables["x"].landmarks)
        assert all(0 <= cell <= 2 * len(cuts) for (cell,) in dbn.table())
        assert dbn.context_value(model) == (model.cells(dbn, "x", model.value("x")),)
    bang = next(d for d in grown if str(d) == "DBN#6⟨x : u→(0, +∞) ⇒ bang→1⟩")
    assert bang.cuts["x"] == (-0.926635205745697, 4.8277860497325085)
    assert bang.table() == {(0,): (8, 126), (2,): (44, 67), (4,): (1, 33)}
    before = {d.id: d.table() for d in grown}
    model.insert_landmark("x", 3.9, 12000, LandmarkChange())
    assert {d.id: d.table() for d in grown if d.id in model.dbns} == before
    assert _round_trip(model).dbns[bang.id].cuts == bang.cuts

    plain = Model(SPECS, Params(own_context_cuts=False))
    run(plain, pushing_world(12000, seed=1), period=2000)
    [every] = [d for d in plain.dbns.values() if str(d) == "DBN#6⟨x : u→(0, +∞) ⇒ bang→1⟩"]
    assert every.cuts == {} and len(every.table()) == 8
    keys = set(every.table())
    plain.insert_landmark("x", 3.9, 12000, LandmarkChange())
    assert set(every.table()) != keys  # every cell above the new landmark shifted by two
