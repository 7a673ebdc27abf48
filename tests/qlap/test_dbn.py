"""DBN creation (§3), trials "while the cause persists" (§2) and contexts (§4)."""

import math

import numpy as np
import pytest

from qlap.contexts import binary_entropy, mean_entropy, reliability
from qlap.dbn import DBN
from qlap.events import Event
from qlap.model import Model
from qlap.params import Params
from qlap.protocol import VariableSpec
from qlap.trials import Trials

MOTOR_UP = Event("u", 0.0, math.inf)
LIGHT_ON = Event("light", 1.0, 1.0)
NOISE_ON = Event("noise", 1.0, 1.0)
C_ON, D_ON = Event("c", 1.0, 1.0), Event("d", 1.0, 1.0)
SWITCH = (0.0, 1.0)
SPECS = [VariableSpec("u", "motor", -1, 1)] + [
    VariableSpec(n, "nominal", 0, 1, SWITCH) for n in ("light", "noise", "c", "d", "w")
]


def light_world(steps, seed, light_needs_w=False):
    """A motor that a light follows two steps later (when ``w`` is 1, if asked); a noise
    switch independent of everything; and a switch ``d`` that follows a random switch ``c``."""
    rng = np.random.default_rng(seed)
    u, light, noise, c, d, w = -0.5, 0.0, 0.0, 0.0, 0.0, 0.0
    pending_light, pending_d = {}, {}
    for t in range(1, steps + 1):
        if t % 25 == 0:
            w = float(rng.integers(2))
        if t % 10 == 0:
            u = float(rng.uniform(0.1, 1.0) * (1 if u < 0 else -1))
            if u > 0 and (w == 1.0 or not light_needs_w):
                pending_light[t + 2] = 1.0
            if u < 0:
                pending_light[t + 2] = 0.0
        light = pending_light.pop(t, light)
        if rng.random() < 0.05:
            noise = 1.0 - noise
        if rng.random() < 0.04:
            c = 1.0 - c
            pending_d[t + 2] = c
        d = pending_d.pop(t, d)
        yield {"light": light, "noise": noise, "c": c, "d": d, "w": w}, {"u": u}


def drive(model, stream, start=1, learn=False):
    for t, (reading, motors) in enumerate(stream, start=start):
        model.sense(t, reading)
        model.act(t, motors)
        if learn and t % model.params.learning_period == 0:
            model.discovery.learn_dbns(t)
            model.landmark_learning.learn_landmarks(t)
            model.contexts.grow_contexts(t)
    return model


def pairs(model):
    return {(d.antecedent, d.consequent) for d in model.dbns.values()}


def test_follower_creates_dbn_independent_and_unpredicted_antecedents_do_not():
    model = drive(Model(SPECS, Params()), light_world(2000, seed=1))
    created = model.discovery.learn_dbns(2000)
    found = pairs(model)
    assert (MOTOR_UP, LIGHT_ON) in found
    assert all(d.context == () and d.created_at == 2000 for d in created)
    assert (MOTOR_UP, NOISE_ON) not in found
    assert (C_ON, D_ON) not in found  # c→1 is neither a motor event nor reliably predicted
    # counted from the history at once, the motor DBNs of the light are reliable already, so
    # light→1 and light→0 may now be antecedents (restriction 1); no pair is made twice (rule 3)
    again = model.discovery.learn_dbns(2000)
    assert {d.antecedent for d in again} == {LIGHT_ON, Event("light", 0.0, 0.0)}
    assert not pairs(model) - found - {(d.antecedent, d.consequent) for d in again}
    assert not found & {(d.antecedent, d.consequent) for d in again}
    assert model.discovery.learn_dbns(2000) == []


def test_closed_action_blocks_dbn_creation():
    model = drive(Model(SPECS, Params()), light_world(2000, seed=1))
    model.discovery.learn_dbns(2000, closed=lambda event: event == LIGHT_ON)
    assert (MOTOR_UP, LIGHT_ON) not in pairs(model)


def test_reliably_predicted_antecedent_allows_a_dbn():
    model = drive(Model(SPECS, Params()), light_world(2000, seed=1))
    model.discovery.learn_dbns(2000)
    drive(model, light_world(2000, seed=2), start=2001)
    dbn = model.dbn_for(MOTOR_UP, LIGHT_ON)
    assert dbn.sufficiently_deterministic
    assert model.reliably_predicted(LIGHT_ON)
    successes, trials = dbn.table()[()]
    assert successes == trials and trials >= 90


def test_context_variable_found_on_the_buffered_trials():
    params = Params()
    model = drive(Model(SPECS, params), light_world(4000, seed=3, light_needs_w=True))
    model.discovery.learn_dbns(4000)
    dbn = model.dbn_for(MOTOR_UP, LIGHT_ON)
    assert dbn is not None and not dbn.sufficiently_deterministic
    drive(model, light_world(4000, seed=4, light_needs_w=True), start=4001)
    grown, _ = model.contexts.grow_contexts(8000)
    assert dbn in grown
    assert dbn.context == ("w",)
    # light→0 after u→(−∞, 0) can only happen when the light is on: its own variable helps
    off = model.dbn_for(Event("u", -math.inf, 0.0), Event("light", 0.0, 0.0))
    assert off in grown and off.context == ("light",)
    assert dbn.rel((1,)) > 0.9
    assert dbn.rel((0,)) < 0.1
    assert dbn.sufficiently_deterministic
    assert dbn.brel == dbn.rel((1,))


def test_context_value_and_trials_follow_the_model():
    model = drive(Model(SPECS, Params()), light_world(4000, seed=3, light_needs_w=True))
    model.discovery.learn_dbns(4000)
    drive(model, light_world(4000, seed=4, light_needs_w=True), start=4001)
    model.contexts.grow_contexts(8000)
    dbn = model.dbn_for(MOTOR_UP, LIGHT_ON)
    assert dbn.context_value(model) == (model.value("w"),)
    table = dbn.table()
    assert set(table) == {(0,), (1,)}
    assert dbn.trials((1,)) == table[(1,)][1]


def test_context_grows_to_at_most_the_maximum_size():
    model = drive(
        Model(SPECS, Params(max_context_size=1)), light_world(4000, seed=3, light_needs_w=True)
    )
    model.discovery.learn_dbns(4000)
    drive(model, light_world(4000, seed=4, light_needs_w=True), start=4001)
    model.contexts.grow_contexts(8000)
    drive(model, light_world(4000, seed=5, light_needs_w=True), start=8001)
    assert model.contexts.grow_contexts(12000)[0] == []
    assert model.dbn_for(MOTOR_UP, LIGHT_ON).context == ("w",)


def test_trial_succeeds_while_the_cause_persists_beyond_the_window():
    trials = Trials(window=10, max_wait=150)
    values, continuous = np.zeros(2, dtype=np.int64), np.zeros(1)
    trials.start(0, 1, "u", 7, (), values, continuous)
    assert all(trials.step(t, [], []) == [] for t in range(2, 40))
    [(trial, success)] = trials.step(40, [7], [])
    assert (trial.dbn, success) == (0, True)


def test_trial_fails_k_steps_after_the_cause_stops():
    trials = Trials(window=10, max_wait=150)
    values, continuous = np.zeros(2, dtype=np.int64), np.zeros(1)
    trials.start(0, 1, "u", 7, (), values, continuous)
    trials.step(5, [3], ["u"])  # the antecedent held last at step 4
    assert all(trials.step(t, [], []) == [] for t in range(6, 14))
    [(_, success)] = trials.step(14, [], [])
    assert success is False and trials.open == {}


def test_consequent_at_the_step_the_cause_ends_counts_unless_excluded():
    values, continuous = np.zeros(2, dtype=np.int64), np.zeros(1)
    counted = Trials(window=10, max_wait=150)
    counted.start(0, 1, "h", 7, (), values, continuous)
    [(_, success)] = counted.step(5, [7], ["h"])  # h leaves its value as event 7 happens
    assert success is True
    excluded = Trials(window=10, max_wait=150)
    excluded.start(0, 1, "h", 7, (), values, continuous)
    assert excluded.step(5, [7], ["h"], cause_ends={"h"}) == []
    [(_, success)] = excluded.step(6, [7], [], cause_ends={"h"})  # a later one still counts
    assert success is True


def test_trial_fails_at_max_wait():
    trials = Trials(window=10, max_wait=150)
    trials.start(0, 1, "u", 7, (), np.zeros(1, dtype=np.int64), np.zeros(0))
    assert all(trials.step(t, [], []) == [] for t in range(2, 151))
    [(_, success)] = trials.step(151, [], [])
    assert success is False


def test_reliability_and_entropy_formulas():
    assert reliability(3, 4) == pytest.approx(4 / 6)
    assert binary_entropy(0.5) == pytest.approx(1.0)
    assert mean_entropy(np.array([0.0, 10.0]), np.array([10.0, 10.0])) == pytest.approx(
        binary_entropy(1 / 12)
    )


def test_dbn_brel_ignores_values_with_too_few_trials():
    dbn = DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 10, 0.75, 10)
    for _ in range(9):
        dbn.record((0,), np.array([0, 0]), np.zeros(1), True)
    assert dbn.brel == 0.0 and not dbn.sufficiently_deterministic
    dbn.record((0,), np.array([0, 0]), np.zeros(1), True)
    assert dbn.brel == pytest.approx(11 / 12) and dbn.sufficiently_deterministic


def test_best_value_is_the_counted_context_value_with_the_highest_rel():
    dbn = DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 10, 0.75, 10)
    assert dbn.best_value is None
    for value, won, tried in (((0,), 6, 10), ((1,), 9, 9), ((2,), 8, 10)):
        for k in range(tried):
            dbn.record(value, np.array([0, 0]), np.zeros(1), k < won)
    assert dbn.best_value == (2,)  # (1,) is more reliable, but has 9 < 10 trials
    assert dbn.brel == dbn.rel((2,)) == pytest.approx(9 / 12)
    for _ in range(10):
        dbn.record((0,), np.array([0, 0]), np.zeros(1), True)
    assert dbn.best_value == (0,)  # 16 of 20: rel 17/22 > 9/12


def test_candidate_column_is_recounted_in_the_new_quantity_space():
    from qlap.qualitative import QualitativeVariable

    x = QualitativeVariable("x", "magnitude", "x", 0, 10, [])
    dbn = DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 10, 0.75, 10, 2)
    for value in (1.0, 2.0, 6.0, 7.0, 8.0):
        dbn.record((), np.array([0, 0]), np.array([value]), value > 5)
    x.add_landmark(5.0)
    dbn.resize(2, 3, 1)
    dbn.rebuild_candidate(1, 0, x)
    counts = dbn.candidate_counts()
    assert counts[0, 1, :, 0].tolist() == [2, 0, 3]  # trials below, at, above 5
    assert counts[0, 1, :, 1].tolist() == [0, 0, 3]  # successes
    assert counts[0, 0, :, 0].tolist() == [5, 0, 0]  # the other column is untouched


def test_estimate_backs_off_to_the_sub_context_with_enough_trials():
    dbn = DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 10, 0.75, 10)
    dbn.context = ("a", "b")

    def fill(cell, successes, trials):
        for k in range(trials):
            dbn.record(cell, np.array([0, 0]), np.zeros(1), k < successes)

    for cell, (successes, trials) in {
        (0, 0): (9, 10),
        (0, 1): (1, 4),
        (1, 0): (0, 12),
        (1, 1): (2, 3),
    }.items():
        fill(cell, successes, trials)
    assert dbn.estimate((0, 0)) == pytest.approx(10 / 12)  # enough trials: its own rel
    # (0, 1): a = 0 has 14 trials (10 successes), b = 1 has 7 (too few): a's rel
    assert dbn.estimate((0, 1)) == pytest.approx(11 / 16)
    # (1, 1): a = 1 has 15 trials (2), b = 1 has 7: a's rel
    assert dbn.estimate((1, 1)) == pytest.approx(3 / 17)
    # (1, 2), never seen: a = 1 (15 trials, 2) and b = 2 (none): a's rel
    assert dbn.estimate((1, 2)) == pytest.approx(3 / 17)
    # (2, 2): neither sub-context has trials: rel over all 29 trials, 12 successes
    assert dbn.estimate((2, 2)) == pytest.approx(13 / 31)
    # (2, 0): b = 0 has 22 trials (9): b's rel
    assert dbn.estimate((2, 0)) == pytest.approx(10 / 24)
    # when both sub-contexts qualify, the lower rel: b = 1 now has 12 trials (6 successes)
    fill((2, 1), 3, 5)
    assert dbn.estimate((1, 1)) == pytest.approx(3 / 17)
    assert dbn.estimate((0, 1)) == pytest.approx(7 / 14)


PRECURSOR_SPECS = [VariableSpec("u", "motor", -1, 1)] + [
    VariableSpec(n, "nominal", 0, 1, SWITCH) for n in ("light", "w", "f")
]


def precursor_world(steps, seed, start=1):
    """The light pulses two steps after the motor goes up when ``w`` is 1 — and, whatever the
    motor does, at random a fifth of the steps while ``f`` is 1 (70 % of the time)."""
    rng = np.random.default_rng(seed)
    u, w, f = -0.5, 0.0, 0.0
    pending = {}
    for t in range(start, start + steps):
        if t % 45 == 0:
            w = float(rng.integers(2))
        if t % 35 == 0:
            f = float(rng.random() < 0.7)
        if t % 30 == 0:
            u = float(rng.uniform(0.1, 1.0) * (1 if u < 0 else -1))
            if u > 0 and w == 1.0:
                pending[t + 2] = 1.0
        light = pending.pop(t, 0.0)
        if f == 1.0 and rng.random() < 0.2:
            light = 1.0
        yield {"light": light, "w": w, "f": f}, {"u": u}


@pytest.mark.parametrize(("already", "flushed"), [(0, 512), (100, 512), (255, 768)])
def test_record_many_is_record_one_at_a_time(already, flushed):
    """Trials replayed from the history in one call (§3) leave the DBN as one call per trial
    would: the CPT, the candidate counts, the buffered samples and values in order, and the
    trials still pending (so ``samples_written``, which says when a context is judged again)."""
    rng = np.random.default_rng(4)
    values = rng.integers(0, 3, size=(already + 600, 2))
    readings = rng.normal(size=(already + 600, 1))
    success = rng.random(already + 600) < 0.3
    one, many = (DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 500, 0.75, 10) for _ in range(2))
    for i in range(already + 600):
        one.record((), values[i], readings[i], bool(success[i]))
    for i in range(already):
        many.record((), values[i], readings[i], bool(success[i]))
    many.record_many((), values[already:], readings[already:], success[already:])
    assert many.samples_written == one.samples_written == flushed
    assert many.table() == one.table() == {(): (int(success.sum()), already + 600)}
    assert np.array_equal(many.candidate_counts(), one.candidate_counts())
    assert np.array_equal(many.filled_samples()[0], one.filled_samples()[0])
    assert np.array_equal(many.filled_samples()[1], one.filled_samples()[1])
    assert np.array_equal(many.filled_values(), one.filled_values())
    assert many.samples_written == already + 600


def test_estimate_keeps_its_marginals_current():
    """The sub-context counts behind ``estimate`` (§6's Q from the model) follow each new
    trial: a DBN asked along the way answers as one asked only at the end."""
    rng = np.random.default_rng(7)
    asked, fresh = (DBN(0, MOTOR_UP, LIGHT_ON, 0, 2, 3, 1, 50, 0.75, 10, 2) for _ in range(2))
    asked.context = fresh.context = ("light", "noise")
    cells = [(int(a), int(b)) for a, b in rng.integers(0, 3, size=(400, 2))]
    wins = rng.random(400) < 0.4
    for i, (cell, won) in enumerate(zip(cells, wins, strict=True)):
        for dbn in (asked, fresh):
            dbn.record(cell, np.array([cell[0], cell[1]]), np.array([0.0]), bool(won))
        if i % 7 == 0:
            asked.estimate((2, 9))  # an unseen cell: answered from its sub-contexts
    for value in [(0, 0), (2, 9), (9, 1), (9, 9)]:
        assert asked.estimate(value) == fresh.estimate(value)
    assert round(fresh.estimate((9, 9)), 4) == round(reliability(wins.sum(), 400), 4)


# --- the CPT's small rules, one literal each ---------------------------------------------------

X_UP = Event("x'", 0.0, math.inf)


def _bare_dbn(context=(), max_context_size=2, dbn_id=3) -> DBN:
    """A DBN over 3 variables of up to 4 values, 2 sample columns, buffer 20."""
    dbn = DBN(dbn_id, MOTOR_UP, X_UP, 0, 3, 4, 2, 20, 0.75, 10, max_context_size)
    dbn.context = context
    return dbn


def _record(dbn: DBN, value: tuple, successes: int, trials: int) -> None:
    values, continuous = np.zeros(3, dtype=np.int64), np.array([0.5, 1.5])
    for i in range(trials):
        dbn.record(value, values, continuous, i < successes)


def test_an_unseen_context_value_has_no_trials_and_the_prior_rel():
    dbn = _bare_dbn(("a",))
    _record(dbn, (1,), 9, 10)
    assert (dbn.trials((2,)), dbn.rel((2,)), dbn.trials((1,))) == (0, 0.5, 10)
    assert _bare_dbn(("a",)).estimate((0,)) == 0.5  # no trial anywhere: (0 + 1) / (0 + 2)


def test_estimate_takes_a_sub_context_with_exactly_min_context_count_trials():
    dbn = _bare_dbn(("a", "b"))
    _record(dbn, (0, 0), 3, 3)  # too few of its own
    _record(dbn, (0, 1), 1, 7)  # with (0, 0): a = 0 has exactly min_context_count = 10
    _record(dbn, (1, 1), 20, 20)
    assert dbn.estimate((0, 0)) == reliability(4, 10)  # a = 0 (b = 0 has only 3)
    assert dbn.estimate((1, 1)) == reliability(20, 20)  # its own: 20 trials
    assert dbn.estimate((2, 2)) == reliability(24, 30)  # nothing matches: over all trials


def test_a_dbn_names_itself_with_its_context():
    assert repr(_bare_dbn()) == "DBN#3⟨∅ : u→(0, +∞) ⇒ x'→+⟩"
    assert repr(_bare_dbn(("x", "light"))) == "DBN#3⟨x, light : u→(0, +∞) ⇒ x'→+⟩"


def test_candidate_rows_come_in_the_order_values_are_first_seen():
    dbn = _bare_dbn(("a",))
    for value in [(2,), (0,), (2,), (1,)]:
        _record(dbn, value, 1, 1)
    assert dbn.row_values() == [(2,), (0,), (1,)]


def test_a_full_context_counts_no_candidates_and_a_restart_forgets_them():
    full = _bare_dbn(("a",), max_context_size=1)
    _record(full, (0,), 5, 10)
    assert int(full.candidate_counts().sum()) == 0
    growing = _bare_dbn(("a",), max_context_size=2)
    _record(growing, (0,), 5, 10)
    assert int(growing.candidate_counts()[:, :, :, 0].sum()) == 3 * 10  # trials per variable
    growing.restart_candidates()
    assert int(growing.candidate_counts().sum()) == 0
    assert set(growing.sample_rows.tolist()) == {-1}


def test_candidate_rows_grow_past_the_first_four_keeping_their_counts():
    dbn = _bare_dbn(("a",))
    for k in range(6):
        _record(dbn, (k,), 0, k + 1)
    counts = dbn.candidate_counts()
    assert counts.shape == (6, 3, 4, 2) and dbn.candidates.shape[0] == 8  # 4, then 2 · 4
    assert counts[:, 0, 0, 0].tolist() == [1, 2, 3, 4, 5, 6]  # each row's trials, kept


def test_the_cpt_recounted_from_the_buffer_under_a_context_or_none():
    dbn = _bare_dbn(("a",), max_context_size=2)
    _record(dbn, (0,), 3, 5)
    _record(dbn, (1,), 1, 3)
    dbn.set_context_from_buffer((), None)  # back to the empty context: every buffered trial
    assert (dbn.context, dbn.table()) == ((), {(): (4, 8)})
    assert dbn.candidates.shape[0] == 4
    values = np.array([[0], [0], [1], [1], [1], [2], [2], [2]])
    dbn.set_context_from_buffer(("b",), values)  # the same 8 trials, under b's values now
    assert dbn.table() == {(0,): (2, 2), (1,): (1, 3), (2,): (1, 3)}
    assert dbn.brel == 0.0 and int(dbn.candidate_counts().sum()) == 0  # restarted
    dbn.set_context_from_buffer(("b", "c"), np.zeros((8, 2), dtype=int))  # full: no candidates
    assert dbn.table() == {(0, 0): (4, 8)} and dbn.candidates.shape[0] == 0


def test_resizing_for_a_revealed_variable_keeps_every_count_and_sample():
    dbn = _bare_dbn(("a",))
    _record(dbn, (1,), 2, 5)
    before = dbn.candidate_counts().copy()
    dbn.resize(3, 4, 2)  # the same sizes: nothing changes
    assert (dbn.candidates.shape, dbn.sample_values.shape, dbn.samples.shape) == (
        (4, 3, 4, 2),
        (20, 3),
        (20, 2),
    )
    dbn.resize(4, 4, 2)  # one more variable
    dbn.resize(4, 6, 3)  # longer quantity spaces, one more sample column
    assert (dbn.candidates.shape, dbn.sample_values.shape, dbn.samples.shape) == (
        (4, 4, 6, 2),
        (20, 4),
        (20, 3),
    )
    counts = dbn.candidate_counts()
    assert (counts[:, :3, :4] == before).all() and int(
        counts[:, 3:].sum() + counts[:, :, 4:].sum()
    ) == 0
    assert dbn.sample_values[:5].tolist() == [[0, 0, 0, -1]] * 5  # the new variable: unknown
    assert dbn.sample_values.dtype == np.int16 and dbn.candidates.dtype == before.dtype
    samples, labels = dbn.filled_samples()
    assert samples[:, :2].tolist() == [[0.5, 1.5]] * 5 and np.isnan(samples[:, 2]).all()
    assert labels.tolist() == [1, 1, 0, 0, 0]
