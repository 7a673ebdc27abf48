"""Quantity spaces and qualitative variables (§1)."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from qlap.params import Params
from qlap.protocol import VariableSpec
from qlap.qualitative import (
    DIRECTION_NEGATIVE,
    DIRECTION_POSITIVE,
    DIRECTION_ZERO,
    LandmarkError,
    QualitativeVariable,
    coarse_indices,
    index_of_bounds,
    interval_index,
    qualitative_variables,
    value_bounds,
)

LANDMARKS = [-1.0, 2.0, 5.0]


@pytest.mark.parametrize(
    ("reading", "index"),
    [(-3.0, 0), (-1.0, 1), (0.0, 2), (2.0, 3), (3.5, 4), (5.0, 5), (9.0, 6)],
)
def test_index_below_at_between_and_above_landmarks(reading, index):
    assert interval_index(LANDMARKS, reading, 0.0) == index


def test_empty_quantity_space_has_one_value():
    assert interval_index([], 123.0, 0.0) == 0
    assert value_bounds([], 0) == (-math.inf, math.inf)


def test_reading_within_tolerance_sits_at_the_landmark():
    assert interval_index(LANDMARKS, 2.0 + 1e-7, 1e-6) == 3
    assert interval_index(LANDMARKS, 2.0 - 1e-7, 1e-6) == 3
    assert interval_index(LANDMARKS, 2.0 + 1e-5, 1e-6) == 4


def test_bounds_of_every_value():
    assert [value_bounds(LANDMARKS, i) for i in range(7)] == [
        (-math.inf, -1.0),
        (-1.0, -1.0),
        (-1.0, 2.0),
        (2.0, 2.0),
        (2.0, 5.0),
        (5.0, 5.0),
        (5.0, math.inf),
    ]


def test_index_of_bounds_finds_values_and_rejects_split_intervals():
    assert index_of_bounds(LANDMARKS, -1.0, 2.0) == 2
    assert index_of_bounds(LANDMARKS, 5.0, math.inf) == 6
    assert index_of_bounds(LANDMARKS, -math.inf, -1.0) == 0
    assert index_of_bounds(LANDMARKS, 2.0, 2.0) == 3
    assert index_of_bounds(LANDMARKS, -1.0, 5.0) is None  # split by 2.0
    assert index_of_bounds(LANDMARKS, 3.0, 3.0) is None
    assert index_of_bounds([], -math.inf, math.inf) == 0


def test_kinds_made_from_world_variables():
    params = Params()
    magnitude, direction = qualitative_variables(VariableSpec("h_x", "continuous", -5, 5), params)
    (motor,) = qualitative_variables(VariableSpec("u_x", "motor", -1, 1), params)
    (bang,) = qualitative_variables(VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0)), params)
    assert (magnitude.name, magnitude.kind, magnitude.landmarks) == ("h_x", "magnitude", [])
    assert (direction.name, direction.kind, direction.landmarks) == ("h_x'", "direction", [0.0])
    assert (motor.name, motor.kind, motor.landmarks) == ("u_x", "motor", [0.0])
    assert (bang.name, bang.kind, bang.codes) == ("bang", "nominal", (0.0, 1.0))
    assert magnitude.tolerance == pytest.approx(1e-5)
    assert [v.learns_landmarks for v in (magnitude, direction, motor, bang)] == [
        True,
        False,
        True,
        False,
    ]


def test_direction_dead_band_and_per_variable_override():
    params = Params(direction_deadband=0.01, direction_deadbands=(("h_y", 0.5),))
    _, hx = qualitative_variables(VariableSpec("h_x", "continuous", -5, 5), params)
    _, hy = qualitative_variables(VariableSpec("h_y", "continuous", -5, 5), params)
    assert [hx.direction_index(d) for d in (-0.02, -0.01, 0.0, 0.01, 0.02)] == [
        DIRECTION_NEGATIVE,
        DIRECTION_ZERO,
        DIRECTION_ZERO,
        DIRECTION_ZERO,
        DIRECTION_POSITIVE,
    ]
    assert hy.direction_index(0.4) == DIRECTION_ZERO
    assert hy.direction_index(0.6) == DIRECTION_POSITIVE
    changes = [-0.02, -0.01, 0.0, 0.01, 0.02]
    assert hx.direction_indices(changes).tolist() == [hx.direction_index(d) for d in changes]


def test_vectorised_indices_of_a_nominal_variable_are_its_nearest_codes():
    [bang] = qualitative_variables(VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0)), Params())
    readings = [0.0, 1.0, 0.2, 0.9]
    assert bang.indices(readings).tolist() == [0, 1, 0, 1] == [bang.index(x) for x in readings]


def test_motor_set_exactly_to_a_landmark_sits_there():
    (motor,) = qualitative_variables(VariableSpec("u", "motor", -1, 1), Params())
    assert [motor.index(x) for x in (-0.5, 0.0, 1e-12, 0.5)] == [0, 1, 2, 2]


def test_nominal_values_are_their_codes():
    (bang,) = qualitative_variables(VariableSpec("bang", "nominal", 0, 1, (0.0, 1.0)), Params())
    assert [bang.index(0.0), bang.index(1.0)] == [0, 1]
    assert bang.bounds(1) == (1.0, 1.0)
    assert bang.index_of(1.0, 1.0) == 1
    with pytest.raises(LandmarkError):
        bang.add_landmark(0.5)


def test_add_landmark_returns_split_interval_and_rejects_bad_values():
    variable = QualitativeVariable("x", "magnitude", "x", 0, 10, [2.0, 5.0])
    assert variable.add_landmark(3.0) == 2
    assert variable.landmarks == [2.0, 3.0, 5.0]
    with pytest.raises(LandmarkError, match="already has"):
        variable.add_landmark(3.0)
    with pytest.raises(LandmarkError, match="not finite"):
        variable.add_landmark(math.inf)


def test_json_round_trip_keeps_infinite_bounds():
    _, direction = qualitative_variables(VariableSpec("h_x", "continuous", -5, 5), Params())
    data = direction.to_json()
    assert (data["low"], data["high"]) == ("-inf", "inf")
    assert QualitativeVariable.from_json(data) == direction


finite = st.floats(-100, 100, allow_nan=False)
landmark_sets = st.lists(finite, min_size=0, max_size=6, unique=True).map(sorted)


@given(landmark_sets, finite, finite)
def test_qualitative_value_is_monotone_in_the_reading(landmarks, a, b):
    low, high = min(a, b), max(a, b)
    assert interval_index(landmarks, low, 1e-6) <= interval_index(landmarks, high, 1e-6)


@given(landmark_sets, finite, finite, finite)
def test_adding_a_landmark_never_merges_two_values(landmarks, new, a, b):
    variable = QualitativeVariable("x", "magnitude", "x", -100, 100, list(landmarks))
    before = (variable.index(a), variable.index(b))
    if new in landmarks:
        return
    variable.add_landmark(new)
    after = (variable.index(a), variable.index(b))
    if before[0] != before[1]:
        assert after[0] != after[1]
        assert (before[0] < before[1]) == (after[0] < after[1])


@given(landmark_sets, finite)
def test_bounds_contain_the_reading(landmarks, x):
    low, high = value_bounds(landmarks, interval_index(landmarks, x, 0.0))
    assert low <= x <= high


def test_coarse_indices_map_each_value_into_the_cells_of_a_subset_of_the_landmarks():
    # landmarks 1 2 3 4, cuts 2 and 4: (−∞,1) 1 (1,2) → below 2; 2 stays a point; (2,3) 3
    # (3,4) → between 2 and 4; 4 a point; (4,+∞) above
    assert coarse_indices([1.0, 2.0, 3.0, 4.0], [2.0, 4.0]).tolist() == [0, 0, 0, 1, 2, 2, 2, 3, 4]
    assert coarse_indices([1.0, 2.0, 3.0], []).tolist() == [0] * 7
    assert coarse_indices([1.0, 2.0], [1.0, 2.0]).tolist() == [0, 1, 2, 3, 4]
