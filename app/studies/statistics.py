"""Statistics of a study: mean ± standard error curves, area under the reward curve, Welch's
t-test between conditions, and time to half the final reward (§9; the paper's Fig. 3,
"Error bars are standard error").

Everything here is pure: arrays in (one row per agent, one column per evaluation point, NaN where
an agent has not reached that point yet), numbers and Markdown out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

AREA_UNIT_STEPS = 10_000
"""The area under the reward curve is in reward × (10 000 steps), one evaluation interval."""


@dataclass(frozen=True)
class Curve:
    """Mean ± standard error over agents at each step; ``agents`` counts the agents present."""

    steps: tuple[int, ...]
    mean: tuple[float, ...]
    stderr: tuple[float, ...]
    agents: tuple[int, ...]

    def to_dict(self) -> dict:
        """JSON-ready, NaN as ``None``."""
        return {
            "steps": list(self.steps),
            "mean": [_finite_or_none(v) for v in self.mean],
            "stderr": [_finite_or_none(v) for v in self.stderr],
            "agents": list(self.agents),
        }


@dataclass(frozen=True)
class WelchTest:
    """Welch's unequal-variances t-test of ``first`` against ``second``."""

    first: str
    second: str
    statistic: float
    p_value: float
    degrees_of_freedom: float


def mean_curve(steps: Sequence[int], values: np.ndarray) -> Curve:
    """Mean and standard error (sample s.d. / √n) over the agents (rows) at each step (column).

    NaN entries (an agent not there yet) are left out; with one agent the error is NaN (a
    standard error needs two), with none both are NaN.
    """
    matrix = np.asarray(values, dtype=float).reshape(-1, len(steps))
    counts = np.sum(~np.isnan(matrix), axis=0)
    means, errors = [], []
    for column, n in zip(matrix.T, counts, strict=True):
        present = column[~np.isnan(column)]
        means.append(float(present.mean()) if n else math.nan)
        errors.append(_stderr(present))
    return Curve(
        tuple(int(s) for s in steps), tuple(means), tuple(errors), tuple(int(n) for n in counts)
    )


def _stderr(values: np.ndarray) -> float:
    if values.size < 2:
        return math.nan
    return float(values.std(ddof=1) / math.sqrt(values.size))


def area_under_curve(steps: Sequence[int], values: np.ndarray) -> np.ndarray:
    """Each agent's area under its reward curve (trapezoid rule), in reward × 10 000 steps.

    An agent with any missing point has NaN: areas are only compared over the same span.
    """
    matrix = np.asarray(values, dtype=float).reshape(-1, len(steps))
    x = np.asarray(steps, dtype=float) / AREA_UNIT_STEPS
    if len(steps) < 2:
        return np.full(matrix.shape[0], math.nan)
    return np.trapezoid(matrix, x, axis=1)


def welch_test(first: str, a: np.ndarray, second: str, b: np.ndarray) -> WelchTest | None:
    """Welch's t-test (scipy) between two samples, NaNs dropped; ``None`` with < 2 in either."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a, b = a[~np.isnan(a)], b[~np.isnan(b)]
    if a.size < 2 or b.size < 2:
        return None
    if np.ptp(a) == 0 and np.ptp(b) == 0:  # no spread: t is not defined (scipy: nan or noise)
        return WelchTest(first, second, math.nan, math.nan, math.nan)
    result = stats.ttest_ind(a, b, equal_var=False)
    return WelchTest(first, second, float(result.statistic), float(result.pvalue), float(result.df))


def time_to_half_final(curve: Curve) -> int | None:
    """The first step at which the mean reward reaches half its final value.

    ``None`` when the final mean is not positive (half of a penalty is no milestone) or missing.
    """
    finite = [(s, m) for s, m in zip(curve.steps, curve.mean, strict=True) if math.isfinite(m)]
    if not finite or finite[-1][1] <= 0:
        return None
    half = finite[-1][1] / 2
    return next(s for s, m in finite if m >= half)


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def format_mean(mean: float, stderr: float, digits: int = 2) -> str:
    """``"1.23 ± 0.45"``; ``"—"`` where there is no value."""
    if not math.isfinite(mean):
        return "—"
    if not math.isfinite(stderr):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {stderr:.{digits}f}"


def reward_table(curves: Mapping[str, Curve]) -> str:
    """Markdown: evaluation reward at each step (rows), a column per condition (mean ± s.e., n)."""
    names = list(curves)
    steps = sorted({s for c in curves.values() for s in c.steps})
    lines = ["| step | " + " | ".join(names) + " |", "|---:|" + "---:|" * len(names)]
    for step in steps:
        cells = [_cell_at(curves[name], step) for name in names]
        lines.append(f"| {step} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _cell_at(curve: Curve, step: int) -> str:
    if step not in curve.steps:
        return "—"
    i = curve.steps.index(step)
    return f"{format_mean(curve.mean[i], curve.stderr[i])} (n={curve.agents[i]})"


def summary_table(
    areas: Mapping[str, np.ndarray], curves: Mapping[str, Curve], test: WelchTest | None
) -> str:
    """Markdown: per condition, the area under the reward curve (mean ± s.e.) and the time to
    half the final reward; then the Welch test line."""
    lines = [
        "| condition | agents | area under reward curve | final reward "
        "| first step at half the final reward |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, area in areas.items():
        finite = area[~np.isnan(area)]
        mean = float(finite.mean()) if finite.size else math.nan
        half = time_to_half_final(curves[name])
        final = _final(curves[name])
        lines.append(
            f"| {name} | {finite.size} | {format_mean(mean, _stderr(finite))} | "
            f"{final} | {half if half is not None else 'not reached'} |"
        )
    lines.append("")
    lines.append(welch_sentence(test))
    return "\n".join(lines)


def _final(curve: Curve) -> str:
    finite = [i for i, m in enumerate(curve.mean) if math.isfinite(m)]
    if not finite:
        return "—"
    i = finite[-1]
    return format_mean(curve.mean[i], curve.stderr[i])


def gain_sentence(gains: Mapping[str, np.ndarray], test: WelchTest | None) -> str:
    """Markdown: each condition's area under (reward − the agent's own babbling baseline), and
    Welch's test on it. Agents are evaluated on their own episodes, so baselines differ between
    agents; the gain is what the agent adds to babbling."""
    parts = []
    for name, area in gains.items():
        finite = area[~np.isnan(area)]
        mean = float(finite.mean()) if finite.size else math.nan
        parts.append(f"{name} {format_mean(mean, _stderr(finite))}")
    line = (
        "Gain over each agent's own babbling baseline (area under reward − baseline, reward × "
        f"10000 steps): {'; '.join(parts)}."
    )
    return line + " " + welch_sentence(test, "the gain")


def welch_sentence(test: WelchTest | None, on: str = "the area") -> str:
    """One line stating the test's result on ``on`` (or why there is none)."""
    if test is None:
        return (
            f"Welch's t-test on {on}: not computed (fewer than 2 complete agents in a condition)."
        )
    if not (math.isfinite(test.statistic) and math.isfinite(test.p_value)):
        return (
            f"Welch's t-test on {on}, {test.first} vs {test.second}: not defined (no spread "
            "within either condition: every agent of each has the same value)."
        )
    return (
        f"Welch's t-test on {on}, {test.first} vs {test.second}: "
        f"t = {test.statistic:.3f}, df = {test.degrees_of_freedom:.1f}, p = {test.p_value:.4g}."
    )
