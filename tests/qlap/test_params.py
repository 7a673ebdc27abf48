"""Every parameter is documented here and in the README's table (STYLE.md, "sqlite-utils")."""

import dataclasses
import json
import re
from pathlib import Path

import pytest

from qlap.params import Params, field_docs, parameter_table

README = Path(__file__).resolve().parents[2] / "README.md"


def _section(name):
    text = README.read_text(encoding="utf-8")
    match = re.search(f"<!-- section:{name} -->(.*?)<!-- /section:{name} -->", text, re.S)
    assert match, f"README has no section {name}"
    return match.group(1)


def test_every_field_has_a_docstring_with_its_source():
    docs = field_docs()
    for field in dataclasses.fields(Params):
        assert field.name in docs, f"{field.name} has no docstring"
        assert re.match(r"\[(paper|ours)", docs[field.name]), f"{field.name}: no [paper]/[ours]"


def test_readme_table_lists_every_field_as_documented():
    section = _section("parameters")
    assert parameter_table() in section, (
        "README parameter table is out of date: paste qlap.params.parameter_table()"
    )
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    assert [row.split("`")[1] for row in rows] == [f.name for f in dataclasses.fields(Params)]


def test_changed_defaults_give_a_reason():
    for name, doc in field_docs().items():
        if doc.startswith("[ours, was") or doc.startswith("[ours, new"):
            assert " Changed: " in doc, f"{name} changed without a reason"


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


def test_with_overrides_checks_names_types_and_choices():
    params = Params().with_overrides(
        {"replay_history": True, "min_pair_lift": 2, "plan_choice": "state"}
    )
    assert (params.replay_history, params.min_pair_lift, params.plan_choice) == (True, 2.0, "state")
    assert isinstance(params.min_pair_lift, float)
    for values, message in (
        ({"nope": 1}, "unknown parameter 'nope'"),
        ({"soon_window": 2.5}, "bad value for soon_window: 2.5 (a int like 10)"),
        ({"soon_window": True}, "bad value for soon_window: True (a int like 10)"),
        ({"replay_history": 1}, "bad value for replay_history: 1 (a bool like False)"),
        ({"plan_choice": "greedy"}, "plan_choice must be one of 'success', 'state', not 'greedy'"),
        ({"direction_deadbands": []}, "bad value for direction_deadbands"),
    ):
        with pytest.raises(ValueError, match=re.escape(message)):
            Params().with_overrides(values)
