"""Statistics of a study (app/studies/statistics.py): literal values for mean ± s.e., area,
Welch's t-test and time to half the final reward (§9)."""

import math

import numpy as np
import pytest

from app.studies.statistics import (
    Curve,
    area_under_curve,
    mean_curve,
    reward_table,
    summary_table,
    time_to_half_final,
    welch_test,
)

NAN = math.nan


def test_mean_curve_gives_mean_and_standard_error_per_step():
    curve = mean_curve([10_000, 20_000], np.array([[1.0, 2.0], [3.0, 6.0]]))
    assert curve.steps == (10_000, 20_000)
    assert curve.mean == (2.0, 4.0)
    # s.d. with ddof=1 of (1, 3) is sqrt(2); / sqrt(2) = 1. Of (2, 6): 2*sqrt(2)/sqrt(2) = 2.
    assert curve.stderr == pytest.approx((1.0, 2.0))
    assert curve.agents == (2, 2)


def test_mean_curve_leaves_out_agents_not_there_yet():
    curve = mean_curve([1, 2, 3], np.array([[1.0, 2.0, NAN], [3.0, NAN, NAN]]))
    assert curve.mean[:2] == (2.0, 2.0)
    assert math.isnan(curve.stderr[1])  # one agent: no standard error
    assert curve.agents == (2, 1, 0)
    assert math.isnan(curve.mean[2])
    assert curve.to_dict()["mean"] == [2.0, 2.0, None]


def test_area_is_the_trapezoid_in_units_of_ten_thousand_steps():
    areas = area_under_curve([0, 10_000, 20_000], np.array([[0.0, 2.0, 2.0], [1.0, 1.0, NAN]]))
    assert areas[0] == pytest.approx(1.0 + 2.0)
    assert math.isnan(areas[1])


def test_welch_matches_the_textbook_formula():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([2.0, 3.0, 5.0])
    test = welch_test("transfer", a, "non-transfer", b)
    va, vb = a.var(ddof=1) / 3, b.var(ddof=1) / 3
    assert test.statistic == pytest.approx((a.mean() - b.mean()) / math.sqrt(va + vb))
    assert test.degrees_of_freedom == pytest.approx((va + vb) ** 2 / (va**2 / 2 + vb**2 / 2))
    assert test.p_value == pytest.approx(0.28462717876142174)


def test_welch_needs_two_agents_per_condition():
    assert welch_test("a", np.array([1.0]), "b", np.array([1.0, 2.0])) is None


def test_time_to_half_final_is_the_first_step_at_half_the_final_mean():
    curve = Curve((10, 20, 30, 40), (-3.0, 1.0, 2.5, 5.0), (0, 0, 0, 0), (2, 2, 2, 2))
    assert time_to_half_final(curve) == 30
    never = Curve((10, 20), (-3.0, -3.0), (0, 0), (2, 2))
    assert time_to_half_final(never) is None


def test_tables_show_each_condition_and_the_test():
    curves = {
        "transfer": Curve((10_000,), (4.0,), (0.5,), (2,)),
        "non-transfer": Curve((10_000,), (-3.0,), (0.0,), (2,)),
    }
    table = reward_table(curves)
    assert "| 10000 | 4.00 ± 0.50 (n=2) | -3.00 ± 0.00 (n=2) |" in table
    areas = {"transfer": np.array([1.0, 3.0]), "non-transfer": np.array([0.0, 0.0])}
    summary = summary_table(areas, curves, None)
    assert "| transfer | 2 | 2.00 ± 1.00 | 4.00 ± 0.50 | 10000 |" in summary
    assert "| non-transfer | 2 | 0.00 ± 0.00 | -3.00 ± 0.00 | not reached |" in summary
    assert "not computed" in summary


def test_welch_on_samples_without_spread_says_so_instead_of_nan():
    from app.studies.statistics import welch_sentence, welch_test

    test = welch_test("transfer", np.array([0.4, 0.4, 0.4]), "non-transfer", np.array([0.4, 0.4]))
    assert welch_sentence(test) == (
        "Welch's t-test on the area, transfer vs non-transfer: not defined (no spread within "
        "either condition: every agent of each has the same value)."
    )
