"""Fields of Params that bound one another (qlap/params.py ORDERED; docs/parameters.md)."""

from __future__ import annotations

import dataclasses

import pytest

from qlap.params import ORDERED, Params


@pytest.mark.parametrize(
    ("values", "message"),
    [
        (
            {"babble_min_steps": 20, "babble_max_steps": 5},
            "babble_min_steps (20) must be at most babble_max_steps (5)",
        ),
        ({"soon_window": 200}, "soon_window (200) must be at most max_wait (150)"),
        ({"max_wait": 5}, "soon_window (10) must be at most max_wait (5)"),
        (
            {"event_landmark_lead": 50, "history_steps": 40},
            "event_landmark_lead (50) must be at most history_steps (40)",
        ),
    ],
)
def test_contradictory_fields_are_refused_naming_both(values, message):
    with pytest.raises(ValueError) as refused:
        Params().with_overrides(values)
    assert str(refused.value) == message
    with pytest.raises(ValueError):
        Params(**values)
    with pytest.raises(ValueError):
        Params.from_dict({**Params().to_dict(), **values})


def test_equal_bounds_and_the_defaults_are_fine():
    Params()
    Params().with_overrides({"babble_min_steps": 7, "babble_max_steps": 7})
    Params().with_overrides({"soon_window": 150, "max_wait": 150})
    names = {f.name for f in dataclasses.fields(Params)}
    assert all(low in names and high in names for low, high in ORDERED)
