"""Watch pace (app/runs/pace.py): a cap on steps per second, read from the log as it changes."""

from __future__ import annotations

import pytest

from app.runs.pace import READ_EVERY, Pacer, check_pace


class Clock:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.slept.append(round(seconds, 6))
        self.now += seconds


def test_a_pace_spaces_the_steps_and_a_change_is_taken_at_the_next_look():
    clock = Clock()
    paces = iter([20.0, None])
    pacer = Pacer(lambda: next(paces), clock=clock, sleep=clock.sleep)
    for _ in range(4):
        pacer.wait()
    assert clock.slept == [0.05, 0.05, 0.05]
    clock.now += READ_EVERY  # time for a look at the log: unlimited now
    clock.slept.clear()
    for _ in range(5):
        pacer.wait()
    assert clock.slept == [] and pacer.pace is None


def test_pace_values():
    assert check_pace(None) is None
    assert check_pace(0) is None
    assert check_pace(20) == 20.0
    with pytest.raises(ValueError, match="pace must be between 0 and 1e\\+06"):
        check_pace(-1)
