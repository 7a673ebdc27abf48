"""Synonym variables: magnitudes that are one motion seen from two places [ours].

Two magnitude variables are *synonyms* when, over the history buffer (§5.2), their changes
agree in sign — or are opposite in sign — at nearly every step on which either of them changes
by more than the direction dead-band (§1): the hand's position and its distances to the sides
of the block move together except while the block itself moves. A DBN from one synonym to the
other (``x_lr→(−1.8, 0.2) ⇒ x_rl→(−0.2, 1.8)``) only restates the geometry, and as a plan it
makes one hand-position action call another through chains that use up the time budget
(``Params.synonym_plans``).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np


def synonym_pairs(
    readings: np.ndarray,
    columns: Sequence[str],
    deadbands: Sequence[float],
    agreement: float,
    min_steps: int,
) -> set[frozenset[str]]:
    """The pairs of ``columns`` whose per-step changes in ``readings`` (rows in time order,
    NaN where unknown) agree in sign, or are opposite in sign, on at least ``agreement`` of
    the steps on which either changes by more than its dead-band (``deadbands``, one per
    column), with at least ``min_steps`` such steps."""
    readings = np.asarray(readings, dtype=float)
    if readings.shape[0] < 2 or readings.shape[1] != len(columns):
        return set()
    change = np.diff(readings, axis=0)
    with np.errstate(invalid="ignore"):
        sign = np.where(np.abs(change) > np.asarray(deadbands, dtype=float), np.sign(change), 0.0)
    found = set()
    for i, j in combinations(range(len(columns)), 2):
        a, b = sign[:, i], sign[:, j]
        moving = (a != 0) | (b != 0)
        steps = int(moving.sum())
        if steps < min_steps:
            continue
        same = int(((a == b) & moving).sum())
        opposite = int(((a == -b) & moving).sum())
        if max(same, opposite) >= agreement * steps:
            found.add(frozenset((columns[i], columns[j])))
    return found
