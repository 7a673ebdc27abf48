"""Reliability and entropy of a DBN's counts over context values (§4, §5.1; paper §II-C).

Counts are numpy arrays of trials and successes over context values.  A value with fewer
than ``min_context_count`` trials does not count towards the best reliability.
"""

from __future__ import annotations

import numpy as np

TRIALS = 0
SUCCESSES = 1


def reliability(successes, trials):
    """``rel = (successes + 1) / (trials + 2)`` (Laplace), elementwise."""
    return (np.asarray(successes, dtype=float) + 1.0) / (np.asarray(trials, dtype=float) + 2.0)


def binary_entropy(p):
    """Binary entropy in bits, elementwise (0 at p ∈ {0, 1})."""
    p = np.clip(np.asarray(p, dtype=float), 1e-12, 1 - 1e-12)
    return -(p * np.log2(p) + (1 - p) * np.log2(1 - p))


def best_reliability(successes, trials, min_count: int, axis=None) -> np.ndarray:
    """The largest rel over values with at least ``min_count`` trials; 0 where none counts."""
    trials = np.asarray(trials)
    counted = np.where(trials >= min_count, reliability(successes, trials), 0.0)
    return np.max(counted, axis=axis)


def mean_entropy(successes, trials, axis=None) -> np.ndarray:
    """Trial-weighted mean binary entropy of rel over values; 1 bit where there are no trials."""
    trials = np.asarray(trials, dtype=float)
    weighted = np.sum(trials * binary_entropy(reliability(successes, trials)), axis=axis)
    total = np.sum(trials, axis=axis)
    return np.where(total > 0, weighted / np.maximum(total, 1.0), 1.0)


def potential_reliability(counts: np.ndarray, allowed: np.ndarray, min_count: int) -> float:
    """The best reliability one more context variable could give (0 without counts, §4–5).

    A context landmark is only needed where no existing distinction already gives this.
    """
    if counts.shape[0] == 0 or not allowed.any():
        return 0.0
    trials = counts[..., TRIALS][:, allowed]
    successes = counts[..., SUCCESSES][:, allowed]
    return float(best_reliability(successes, trials, min_count))
