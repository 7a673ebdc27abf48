"""Pair statistics over "soon" windows (§2–3)."""

import pytest

from qlap.statistics import PairStatistics

VARIABLE = {0: "a", 1: "b", 2: "c", 3: "a", 4: "b", 5: "b"}


def _stats(window=3):
    stats = PairStatistics(window, VARIABLE.__getitem__)
    for name in "abc":
        stats.add_variable(name, 1)
    return stats


def _feed(stats, steps, until):
    for t in range(1, until + 1):
        stats.update(t, steps.get(t, []))


def test_pair_counted_once_per_antecedent_when_the_window_closes():
    stats = _stats()
    _feed(stats, {1: [0], 2: [1], 3: [1], 10: [0], 14: [1]}, 20)
    assert stats.count(0) == 2
    assert stats.pairs == {(0, 1): 1}  # the second b came 4 steps after a: outside (t, t+3]
    [candidate] = stats.candidates()
    assert (candidate.antecedent_count, candidate.successes) == (2, 1)
    assert candidate.probability == 0.5


def test_window_still_open_is_not_counted_yet():
    stats = _stats()
    _feed(stats, {5: [0], 6: [1]}, 7)
    assert stats.count(0) == 0 and stats.pairs == {}
    stats.update(8, [])
    assert stats.count(0) == 1 and stats.pairs == {(0, 1): 1}


def test_same_variable_pairs_are_not_counted():
    stats = _stats()
    _feed(stats, {1: [0], 2: [3]}, 10)
    assert stats.pairs == {}


def test_soon_steps_count_distinct_steps():
    stats = _stats()
    # b at 5 covers steps 2,3,4; b at 6 adds step 5; b at 20 covers 17,18,19
    _feed(stats, {5: [1], 6: [1], 20: [1]}, 20)
    assert stats.soon_steps[1] == 7
    assert stats.base_probability(1) == pytest.approx(7 / 20)


def test_quiet_steps_leave_everything_unchanged():
    stats = _stats()
    _feed(stats, {1: [0], 2: [1]}, 10)
    before = stats.to_state()
    for t in range(11, 1000):
        stats.update(t, [])
    after = stats.to_state()
    assert {k: v for k, v in after.items() if k != "now"} == {
        k: v for k, v in before.items() if k != "now"
    }
    assert len(stats.pending) == 0


def test_restart_variable_forgets_its_pairs_and_rebases_the_others():
    stats = _stats()
    steps = {1: [0], 2: [1, 2]}
    _feed(stats, steps, 10)
    assert stats.pairs == {(0, 1): 1, (0, 2): 1}
    stats.restart_variable("b", 10)
    assert stats.pairs == {(0, 2): 1}
    assert stats.count(1) == 0 and stats.soon_steps.get(1) is None
    _feed_from(stats, {12: [0], 13: [1]}, 11, 20)
    assert stats.antecedent_count(0, 1) == 1  # only the occurrence of a after b restarted
    assert stats.antecedent_count(0, 2) == 2
    assert stats.pairs[(0, 1)] == 1


def _feed_from(stats, steps, start, until):
    for t in range(start, until + 1):
        stats.update(t, steps.get(t, []))


def test_state_round_trip():
    stats = _stats()
    _feed(stats, {1: [0], 2: [1, 2], 4: [0]}, 5)
    copy = PairStatistics.from_state(stats.to_state(), VARIABLE.__getitem__)
    for t in range(6, 12):
        stats.update(t, [1] if t == 6 else [])
        copy.update(t, [1] if t == 6 else [])
    assert copy.to_state() == stats.to_state()
