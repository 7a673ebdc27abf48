"""Marginal attribution: reliability, entropy and the choice of a new context variable
(§4; paper §II-C, after Drescher's marginal attribution).

Counts are numpy arrays of trials and successes over context values.  A value with fewer
than ``min_context_count`` trials does not count towards the best reliability.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class ContextChoice:
    """The candidate variable whose addition most improves a DBN, and by how much."""

    variable: int
    entropy_gain: float
    reliability_gain: float
    reliability: float


def choose_context_variable(
    counts: np.ndarray,
    allowed: np.ndarray,
    min_count: int,
    min_entropy_gain: float,
    min_reliability_gain: float,
) -> ContextChoice | None:
    """Pick the candidate that most improves the DBN, if any improves it enough (§4).

    ``counts[row, w, value, TRIALS|SUCCESSES]`` are the trials and successes gathered since
    the last restart, by current context value (``row``), candidate variable ``w`` and its
    value.  Each candidate is compared with its own marginal over its values, so a column
    that started later (a revealed variable) is judged on the same trials.  The candidate
    that lowers the entropy most wins (ranked by the rise in brel instead, a rare context
    value with a high rel such as "the block is already moving" beat the causes); it
    qualifies when one gain reaches its threshold and the entropy does not rise.
    """
    trials = counts[..., TRIALS].astype(float)
    successes = counts[..., SUCCESSES].astype(float)
    base_trials = trials.sum(axis=2)
    base_successes = successes.sum(axis=2)
    base_entropy = mean_entropy(base_successes, base_trials, axis=0)
    base_brel = best_reliability(base_successes, base_trials, min_count, axis=0)
    new_entropy = mean_entropy(successes, trials, axis=(0, 2))
    new_brel = best_reliability(successes, trials, min_count, axis=(0, 2))
    entropy_gain = base_entropy - new_entropy
    reliability_gain = new_brel - base_brel
    qualifies = (
        allowed
        & (base_trials.sum(axis=0) > 0)
        & (entropy_gain >= 0.0)  # never a candidate that makes the CPT less certain
        & ((reliability_gain >= min_reliability_gain) | (entropy_gain >= min_entropy_gain))
    )
    if not qualifies.any():
        return None
    best = int(np.argmax(np.where(qualifies, entropy_gain, -np.inf)))
    return ContextChoice(
        best, float(entropy_gain[best]), float(reliability_gain[best]), float(new_brel[best])
    )


def potential_reliability(counts: np.ndarray, allowed: np.ndarray, min_count: int) -> float:
    """The best reliability one more context variable could give (0 without counts, §4–5).

    A context landmark is only needed where no existing distinction already gives this.
    """
    if counts.shape[0] == 0 or not allowed.any():
        return 0.0
    trials = counts[..., TRIALS][:, allowed]
    successes = counts[..., SUCCESSES][:, allowed]
    return float(best_reliability(successes, trials, min_count))
