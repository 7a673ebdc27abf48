"""Every parameter is documented, in Params and in docs/parameters.md (the generated table)."""

import dataclasses
import json
import re
from pathlib import Path

import pytest

from qlap.params import Params, field_docs, parameter_table

TABLE = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def test_every_field_has_a_short_docstring_with_its_source():
    docs = field_docs()
    for field in dataclasses.fields(Params):
        assert field.name in docs, f"{field.name} has no docstring"
        assert re.match(r"\[(paper|ours)", docs[field.name]), f"{field.name}: no [paper]/[ours]"
        assert len(docs[field.name]) <= 200, f"{field.name}: its docstring is not a short line"


def test_the_parameter_table_lists_every_field_as_documented():
    text = TABLE.read_text(encoding="utf-8")
    assert parameter_table() in text, (
        "docs/parameters.md is out of date: run python -m qlap.params > docs/parameters.md"
    )
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert [row.split("`")[1] for row in rows] == [f.name for f in dataclasses.fields(Params)]


def test_paper_values_are_the_papers():
    params = Params()
    assert (
        params.learning_period,
        params.deterministic_reliability,
        params.max_plans,
        params.closed_success_rate,
        params.dbn_plan_deadline,
        params.min_plan_reliability,
        params.babble_only_steps,
        params.babble_probability,
    ) == (2000, 0.75, 5, 0.75, 100_000, 0.05, 20_000, 0.1)


def test_dict_round_trip_through_json_and_unknown_keys():
    params = dataclasses.replace(Params(), direction_deadbands=(("h_x", 0.02),))
    assert Params.from_dict(json.loads(json.dumps(params.to_dict()))) == params
    assert params.deadband("h_x") == 0.02 and params.deadband("h_y") == 0.01
    with pytest.raises(ValueError, match="unknown QLAP parameter"):
        Params.from_dict({"not_a_parameter": 1})


def test_a_removed_variant_loads_at_its_last_default_and_is_refused_at_any_other_value():
    saved = {**Params().to_dict(), "replay_history": False, "plan_choice": "success"}
    assert Params.from_dict(saved) == Params()
    with pytest.raises(ValueError, match="replay_history = True is a removed variant"):
        Params.from_dict({**saved, "replay_history": True})


def test_with_overrides_checks_names_types_and_choices():
    params = Params().with_overrides(
        {"rest_ends_wait": False, "min_pair_lift": 2, "action_choice": "iac"}
    )
    assert (params.rest_ends_wait, params.min_pair_lift, params.action_choice) == (
        False,
        2.0,
        "iac",
    )
    assert isinstance(params.min_pair_lift, float)
    for values, message in (
        ({"nope": 1}, "unknown parameter 'nope'"),
        ({"soon_window": 2.5}, "bad value for soon_window: 2.5 (a int like 10)"),
        ({"soon_window": True}, "bad value for soon_window: True (a int like 10)"),
        ({"rest_ends_wait": 1}, "bad value for rest_ends_wait: 1 (a bool like True)"),
        ({"action_choice": "x"}, "action_choice must be one of 'random', 'iac', not 'x'"),
        ({"direction_deadbands": []}, "bad value for direction_deadbands"),
    ):
        with pytest.raises(ValueError, match=re.escape(message)):
            Params().with_overrides(values)
