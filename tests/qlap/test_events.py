"""Events and their identity (§2)."""

import json
import math

from qlap.events import Event, EventTable
from qlap.model import Model
from qlap.params import Params
from qlap.protocol import VariableSpec


def test_event_names():
    assert str(Event("u_x", 0.0, math.inf)) == "u_x→(0, +∞)"
    assert str(Event("h_x", -math.inf, 2.5)) == "h_x→(−∞, 2.5)"
    assert str(Event("bang", 1.0, 1.0)) == "bang→1"
    assert str(Event("h_x'", 0.0, math.inf)) == "h_x'→+"
    assert str(Event("h_x'", 0.0, 0.0)) == "h_x'→0"
    assert str(Event("h_x'", -math.inf, 0.0)) == "h_x'→−"


def test_json_round_trip_is_strict_json():
    event = Event("u_x", 0.0, math.inf)
    text = json.dumps(event.to_json(), allow_nan=False)
    assert text == '["u_x", 0.0, "inf"]'
    assert Event.from_json(json.loads(text)) == event


def test_event_table_interns_ids_in_order():
    table = EventTable()
    a, b = Event("a", 1.0, 1.0), Event("b", 0.0, 0.0)
    assert [table.id(a), table.id(b), table.id(a)] == [0, 1, 0]
    assert table.find(Event("c", 0.0, 0.0)) is None
    assert EventTable.from_json(table.to_json()).id(b) == 1


def _model():
    return Model(
        [VariableSpec("u", "motor", -1, 1), VariableSpec("x", "continuous", 0, 10)], Params()
    )


def test_events_happen_on_change_only_and_not_on_the_first_step():
    model = _model()
    assert model.sense(1, {"x": 1.0}) == []
    assert model.act(1, {"u": 0.5}) == []
    assert model.sense(2, {"x": 1.5}) == [Event("x'", 0.0, math.inf)]
    assert model.act(2, {"u": 0.7}) == []
    assert model.sense(3, {"x": 2.0}) == []
    assert model.act(3, {"u": -0.2}) == [Event("u", -math.inf, 0.0)]


def test_event_identity_survives_a_landmark_elsewhere():
    model = _model()
    model.add_landmark("x", 5.0)
    model.sense(1, {"x": 7.0})
    model.act(1, {"u": 0.0})
    above = model.event_for("x", model.value("x"))
    assert above == Event("x", 5.0, math.inf)
    model.add_landmark("x", 2.0)
    assert model.event_for("x", model.value("x")) == above
    assert model.value("x") == 4
    assert model.holds(above)
    assert not model.exists(Event("x", -math.inf, 5.0))
