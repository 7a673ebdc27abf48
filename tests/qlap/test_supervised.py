"""Contexts as supervised learning on a DBN's buffered trials: partitions of one or two cuts
(docs/algorithm.md §4, §5)."""

import numpy as np
import pytest

from qlap.supervised import (
    best_refinements,
    best_refinements_batch,
    cell_terms,
    cut_positions,
    score_cells,
)


def test_cell_terms_are_trial_weighted_laplace_entropies_in_bits():
    # 8 of 8: rel 9/10, h(0.9) = 0.469 bits; an empty cell adds nothing
    assert cell_terms(np.array([8, 0]), np.array([8, 0])).tolist() == pytest.approx(
        [8 * 0.4689955935892812, 0.0]
    )
    # a cell of 2 000 trials (past the first table) still counts
    assert cell_terms(np.array([1000]), np.array([2000]))[0] == pytest.approx(2000.0)


def test_score_cells_gives_the_entropy_sum_and_the_best_counted_rel():
    cells = np.array([0] * 10 + [1] * 10)
    labels = np.array([1] * 10 + [0] * 10)
    h, brel = score_cells(cells, labels, 10)
    assert brel == pytest.approx(11 / 12)
    assert h == pytest.approx(2 * float(cell_terms(np.array([10]), np.array([10]))[0]))
    assert score_cells(cells, labels, 11)[1] == 0.0  # no cell has enough trials


def test_a_lined_up_band_needs_two_cuts_and_they_are_found():
    # success only while 0 < y < 1.8, as when the hand is lined up with the block's side
    y = np.linspace(-3.0, 5.0, 81)
    labels = ((y > 0.0) & (y < 1.8)).astype(np.int8)
    positions = cut_positions(y, labels, lambda v: np.ones(len(v), dtype=bool), 24)
    assert positions.tolist() == pytest.approx([0.05, 1.75])
    groups = np.zeros(len(y), dtype=np.int64)
    one, two = best_refinements(groups, y, labels, positions, 10, 0.0)
    assert two.cuts == pytest.approx((0.05, 1.75))
    assert two.brel == pytest.approx(18 / 19) and two.entropy_sum < one.entropy_sum
    # cuts closer than the separation are not a band
    assert best_refinements(groups, y, labels, positions, 10, 2.0)[1] is None


def test_the_batch_gives_each_variables_answer_as_alone():
    rng = np.random.default_rng(0)
    n = 200
    x = rng.uniform(-2.0, 2.0, size=(n, 3))
    labels = ((x[:, 0] > 0.5) | (x[:, 2] < -1.0)).astype(np.int8)
    groups = rng.integers(0, 3, size=n)
    positions = [np.array([-1.0, 0.0, 0.5, 1.0]), np.array([]), np.array([-1.0, 1.5])]
    separations = [0.4, 0.0, 0.0]
    batch = best_refinements_batch(groups, x, labels, positions, 10, separations)
    assert batch[0][0].cuts == (0.5,)
    assert batch[1] == (None, None)
    assert batch[2][0].cuts == (-1.0,) and batch[2][1].cuts == (-1.0, 1.5)
    # a column's answer does not depend on the others it is batched with (padding, order)
    for v in (0, 2):
        alone = best_refinements(groups, x[:, v], labels, positions[v], 10, separations[v])
        assert batch[v] == alone
        swapped = best_refinements_batch(
            groups,
            x[:, [2 - v, v]],
            labels,
            [positions[2 - v], positions[v]],
            10,
            [separations[2 - v], separations[v]],
        )
        assert swapped[1] == alone
