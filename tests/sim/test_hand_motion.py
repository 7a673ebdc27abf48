"""The hand moves as commanded and stops at its reach (docs/design.md: hand)."""

from __future__ import annotations

import pytest


def test_full_command_moves_the_hand_a_quarter_unit_a_step(driver) -> None:
    driver.go_to(0.0, -1.0)
    readings = [driver.command(1.0, 0.0, 1) for _ in range(8)]
    steps = [b["h_x"] - a["h_x"] for a, b in zip(readings, readings[1:], strict=False)]
    assert steps == pytest.approx([0.25] * 7, abs=1e-3)
    assert readings[-1]["h_y"] == pytest.approx(-1.0, abs=1e-3)


@pytest.mark.parametrize(
    ("u_x", "u_y", "dx", "dy"),
    [
        (0.5, 0.0, 0.125, 0.0),
        (-1.0, 0.0, -0.25, 0.0),
        (0.0, 1.0, 0.0, 0.25),
        (0.0, -0.4, 0.0, -0.1),
        (1.0, -0.5, 0.25, -0.125),
    ],
)
def test_hand_moves_in_the_commanded_direction_at_the_commanded_speed(
    driver, u_x, u_y, dx, dy
) -> None:
    driver.go_to(0.0, -0.5)
    start = driver.command(u_x, u_y, 1)
    end = driver.command(u_x, u_y, 4)
    assert (end["h_x"] - start["h_x"]) / 4 == pytest.approx(dx, abs=1e-3)
    assert (end["h_y"] - start["h_y"]) / 4 == pytest.approx(dy, abs=1e-3)


def test_a_zero_command_holds_the_hand_still(driver) -> None:
    driver.go_to(2.0, -1.0)
    reading = driver.command(0.0, 0.0, 20)
    assert (reading["h_x"], reading["h_y"]) == pytest.approx((2.0, -1.0), abs=1e-3)


@pytest.mark.parametrize(
    ("u_x", "u_y", "name", "limit"),
    [(1.0, 0.0, "h_x", 6.0), (-1.0, 0.0, "h_x", -6.0), (0.0, -1.0, "h_y", -1.5)],
)
def test_hand_stops_at_its_reach(driver, u_x, u_y, name, limit) -> None:
    driver.go_to(0.0, -1.5)
    readings = [driver.command(u_x, u_y, 1) for _ in range(80)]
    assert readings[-1][name] == pytest.approx(limit, abs=1e-3)
    assert max(abs(r[name]) for r in readings) <= abs(limit) + 1e-3
    # Once there it stays: the last 20 readings do not move.
    assert {round(r[name], 4) for r in readings[-20:]} == {round(limit, 4)}


def test_hand_stops_at_its_far_reach(driver) -> None:
    driver.go_to(-6.0, -1.5)
    driver.go_to(-6.0, 4.5)
    readings = [driver.command(0.0, 1.0, 1) for _ in range(20)]
    assert readings[-1]["h_y"] == pytest.approx(5.5, abs=1e-3)
    assert max(r["h_y"] for r in readings) <= 5.5 + 1e-3


def test_commands_beyond_one_are_clipped_to_full_speed(driver) -> None:
    driver.go_to(0.0, 0.0)
    start = driver.command(7.0, -3.0, 1)
    end = driver.command(7.0, -3.0, 2)
    assert (end["u_x"], end["u_y"]) == (1.0, -1.0)
    assert (end["h_x"] - start["h_x"], end["h_y"] - start["h_y"]) == pytest.approx(
        (0.5, -0.5), abs=1e-3
    )
