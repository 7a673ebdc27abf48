"""Every numeric parameter has its range in one place, ``Params``: a value outside it is
refused by ``Params`` itself, by ``qlap run --set`` and by the API alike, with a message naming
the field, the value and the range (docs/parameters.md)."""

from __future__ import annotations

import dataclasses

import pytest

from qlap.params import BIG, Params, field_range, range_text

NUMERIC = [f.name for f in dataclasses.fields(Params) if field_range(f.name) is not None]


def _outside(name: str) -> int | float:
    """A value just outside the range of ``name`` (below it where it has a floor over −10⁹)."""
    low, high = field_range(name)  # type: ignore[misc]
    integer = isinstance(getattr(Params(), name), int)
    if low > -BIG:
        return low - 1 if integer else low - 0.5
    return high + 1 if integer else high * 2.0


def _message(name: str) -> str:
    low, high = field_range(name)  # type: ignore[misc]
    integer = isinstance(getattr(Params(), name), int)
    return f"{name} = {_outside(name)!r} is out of range: {range_text(low, high, integer)}"


def test_every_numeric_field_has_a_range_holding_its_default():
    assert len(NUMERIC) == 49
    assert [f.name for f in dataclasses.fields(Params) if f.name not in NUMERIC] == [
        "direction_deadbands",
        "reachable_contexts_only",
        "persistent_contexts",
        "rest_ends_wait",
        "own_context_cuts",
        "rest_after_setup",
        "retire_deleted_pairs",
        "action_choice",
    ]
    for name in NUMERIC:
        low, high = field_range(name)  # type: ignore[misc]
        assert low <= getattr(Params(), name) <= high, name


@pytest.mark.parametrize("name", NUMERIC)
def test_params_refuses_a_value_out_of_range_naming_field_value_and_range(name):
    with pytest.raises(ValueError) as refused:
        Params(**{name: _outside(name)})
    assert str(refused.value) == _message(name)


@pytest.mark.parametrize("name", NUMERIC)
def test_qlap_run_set_refuses_it_with_the_same_message(name, capsys):
    from app.cli import main

    assert main(["run", "--steps", "10", "--set", f"{name}={_outside(name)!r}"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == f"qlap run: error: {_message(name)}"


@pytest.mark.parametrize("name", NUMERIC)
def test_the_api_refuses_it_with_a_422_naming_it(name, client):
    for path in ("/api/runs", "/api/studies"):
        response = client.post(path, json={"params": {name: _outside(name)}})
        assert response.status_code == 422, response.text
        assert response.json()["message"] == f"params: Value error, {_message(name)}"


def test_the_learning_period_and_the_soon_window_out_of_range_are_named(capsys):
    from app.cli import main

    assert main(["run", "--steps", "10", "--set", "learning_period=0"]) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith("learning_period = 0 is out of range: an integer in [1, 1000000000]")
    )
    with pytest.raises(ValueError, match=r"^soon_window = -2 is out of range"):
        Params(soon_window=-2)


def test_a_direction_deadband_out_of_range_is_named():
    with pytest.raises(ValueError, match=r"direction_deadbands\['h_x'\] = -0.1 is out of range"):
        Params(direction_deadbands=(("h_x", -0.1),))
