"""Context landmarks: the cut of a variable that best separates a DBN's successes from its
failures (docs/algorithm.md §5; paper §II-C).

Pure functions over the DBN's buffer of readings at its antecedent times: the information gain
of every cut between consecutive distinct values, for one variable or for many at once.
"""

import numpy as np


def _entropy(successes: np.ndarray, total: np.ndarray) -> np.ndarray:
    p = np.clip(successes / np.maximum(total, 1), 1e-12, 1 - 1e-12)
    h = -(p * np.log2(p) + (1 - p) * np.log2(1 - p))
    return np.where((successes == 0) | (successes == total), 0.0, h)


def best_context_cut(
    values: np.ndarray,
    labels: np.ndarray,
    brel: float,
    min_count: int,
    min_gain: float,
    min_reliability_gain: float,
    min_evidence: float = 0.0,
) -> tuple[float, float] | None:
    """The midpoint cut with the most information gain that passes every test of §5.1.

    Candidates are midpoints between consecutive sorted values where the label changes; a
    cut needs ``min_count`` samples each side, gain ≥ ``min_gain`` bits, one side's
    reliability ``(s+1)/(n+2)`` at least ``brel + min_reliability_gain``, and evidence
    ``n · gain`` (in nats, half the likelihood-ratio statistic) ≥ ``min_evidence``.
    Returns ``(cut, gain)`` or None.
    """
    n = len(values)
    if n < 2 * min_count:
        return None
    order = np.argsort(values, kind="stable")
    x, y = values[order], labels[order].astype(float)
    left_n = np.arange(1, n)
    left_s = np.cumsum(y)[:-1]
    total_s = y.sum()
    right_n, right_s = n - left_n, total_s - left_s
    gain = (
        _entropy(np.array([total_s]), np.array([n]))[0]
        - (left_n * _entropy(left_s, left_n) + right_n * _entropy(right_s, right_n)) / n
    )
    left_rel = (left_s + 1) / (left_n + 2)
    right_rel = (right_s + 1) / (right_n + 2)
    ok = (
        (x[1:] > x[:-1])
        & (y[1:] != y[:-1])
        & (left_n >= min_count)
        & (right_n >= min_count)
        & (gain >= min_gain)
        & (np.maximum(left_rel, right_rel) >= brel + min_reliability_gain)
        & (n * gain * np.log(2.0) >= min_evidence)
    )
    if not ok.any():
        return None
    i = int(np.argmax(np.where(ok, gain, -np.inf)))
    return float((x[i] + x[i + 1]) / 2.0), float(gain[i])


def best_context_cuts(
    samples: np.ndarray,
    labels: np.ndarray,
    brel: float,
    min_count: int,
    min_gain: float,
    min_reliability_gain: float,
    min_evidence: float = 0.0,
) -> list[tuple[float, float] | None]:
    """:func:`best_context_cut` for every column of ``samples`` at once (same labels).

    Columns with missing values (a variable revealed later) are cut on their known rows.
    """
    n, m = samples.shape
    found: list[tuple[float, float] | None] = [None] * m
    if n < 2 * min_count or m == 0:
        return found
    complete = ~np.isnan(samples).any(axis=0)
    for j in np.flatnonzero(~complete):
        keep = ~np.isnan(samples[:, j])
        found[j] = best_context_cut(
            samples[keep, j],
            labels[keep],
            brel,
            min_count,
            min_gain,
            min_reliability_gain,
            min_evidence,
        )
    columns = np.flatnonzero(complete)
    if len(columns) == 0:
        return found
    block = samples[:, columns]
    order = np.argsort(block, axis=0, kind="stable")
    x = np.take_along_axis(block, order, axis=0)
    y = labels.astype(float)[order]
    left_n = np.arange(1, n, dtype=float)[:, None]
    left_s = np.cumsum(y, axis=0)[:-1]
    total_s = float(labels.sum())
    right_n, right_s = n - left_n, total_s - left_s
    total_h = _entropy(np.array([total_s]), np.array([float(n)]))[0]
    gain = total_h - (left_n * _entropy(left_s, left_n) + right_n * _entropy(right_s, right_n)) / n
    best_side = np.maximum((left_s + 1) / (left_n + 2), (right_s + 1) / (right_n + 2))
    ok = (
        (x[1:] > x[:-1])
        & (y[1:] != y[:-1])
        & (left_n >= min_count)
        & (right_n >= min_count)
        & (gain >= min_gain)
        & (best_side >= brel + min_reliability_gain)
        & (n * gain * np.log(2.0) >= min_evidence)
    )
    scored = np.where(ok, gain, -np.inf)
    rows = np.argmax(scored, axis=0)
    for k, j in enumerate(columns):
        i = rows[k]
        if ok[i, k]:
            found[j] = (float((x[i, k] + x[i + 1, k]) / 2.0), float(gain[i, k]))
    return found
