"""The report of a study: the paper's Figs. 3–6 as mean ± standard error curves with both
conditions overlaid, the per-agent CSV, and the summary table (§9; the paper's
Section V).

:func:`study_summary` is the one source of the numbers: the REST endpoint returns it, the study
page draws it, and :func:`write_report` turns it into files.
"""

from __future__ import annotations

import csv
import math
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from app.studies import statistics as stats
from app.studies.study import SERIES, ConditionData, StudyRecord

CHROMIUM = Path("/usr/bin/chromium")
"""The browser that turns a figure's HTML into a PNG (kaleido needs a download)."""
PNG_SIZE = (1000, 600)


@dataclass(frozen=True)
class Figure:
    """One of the paper's figures: which series it draws and how they are labelled."""

    key: str
    title: str
    y_label: str
    series: tuple[tuple[str, str], ...]


FIGURES = (
    Figure(
        "fig3_reward",
        "Fig. 3: evaluation reward (mean ± s.e.)",
        "reward per episode",
        (("reward", "qa(bang, true)"), ("baseline", "babbling baseline")),
    ),
    Figure(
        "fig4_bang_calls",
        "Fig. 4: exploration calls to qa(bang, true) per interval",
        "calls per interval",
        (("bang_exploration", "exploration"),),
    ),
    Figure(
        "fig5_hand_block_calls",
        "Fig. 5: calls to the hand-relative-to-block actions (x_rl, x_lr, y_tb) per interval",
        "calls per interval",
        (("hand_exploration", "exploration"), ("hand_subaction", "subaction")),
    ),
    Figure("fig6_dbns", "Fig. 6: number of DBNs", "DBNs", (("dbns", "DBNs"),)),
)


class ReportError(RuntimeError):
    """The report could not be written (for example, the study has no runs yet)."""


# --- the numbers ------------------------------------------------------------------------------


def study_summary(record: StudyRecord, data: dict[str, ConditionData]) -> dict:
    """Everything the study page and the report show, JSON-ready."""
    curves = {c: stats.mean_curve(d.steps, d.series["reward"]) for c, d in data.items()}
    areas = {c: stats.area_under_curve(d.steps, d.series["reward"]) for c, d in data.items()}
    # Agents are evaluated on their own episodes (paired only across conditions), so baselines
    # differ from agent to agent; the gain over that baseline is what learning adds.
    gains = {
        c: stats.area_under_curve(d.steps, d.series["reward"] - d.series["baseline"])
        for c, d in data.items()
    }
    summary = _summary(curves, areas)
    gain_test = _welch(gains)
    summary["gain_areas"] = {c: _sample(a) for c, a in gains.items()}
    summary["gain_welch"] = None if gain_test is None else gain_test.__dict__
    return {
        "study": record.to_dict(),
        "conditions": {c: _condition(d) for c, d in data.items()},
        "figures": [_figure(f, data) for f in FIGURES],
        "summary": summary,
        "markdown": {
            "reward_table": stats.reward_table(curves),
            "summary_table": stats.summary_table(areas, curves, _welch(areas))
            + "\n\n"
            + stats.gain_sentence(gains, gain_test),
        },
    }


def _condition(data: ConditionData) -> dict:
    return {
        "offset": data.offset,
        "steps": list(data.steps),
        "runs": list(data.runs),
        "agents": len(data.runs),
    }


def _figure(figure: Figure, data: dict[str, ConditionData]) -> dict:
    traces = []
    for condition, d in data.items():
        for series, label in figure.series:
            curve = stats.mean_curve(d.steps, d.series[series]).to_dict()
            traces.append({"condition": condition, "series": series, "label": label, **curve})
    return {
        "key": figure.key,
        "title": figure.title,
        "y_label": figure.y_label,
        "x_label": "steps (the transfer condition: steps after the variables appear)",
        "traces": traces,
    }


def _welch(areas: dict[str, np.ndarray]) -> stats.WelchTest | None:
    if len(areas) != 2:
        return None
    (a, va), (b, vb) = areas.items()
    return stats.welch_test(a, va, b, vb)


def _summary(curves: dict[str, stats.Curve], areas: dict[str, np.ndarray]) -> dict:
    test = _welch(areas)
    return {
        "area_unit_steps": stats.AREA_UNIT_STEPS,
        "areas": {c: _sample(a) for c, a in areas.items()},
        "welch": None if test is None else test.__dict__,
        "half_final_step": {c: stats.time_to_half_final(k) for c, k in curves.items()},
    }


def _sample(values: np.ndarray) -> dict:
    finite = values[~np.isnan(values)]
    curve = stats.mean_curve([0], finite.reshape(-1, 1))
    return {
        "mean": _none(curve.mean[0]),
        "stderr": _none(curve.stderr[0]),
        "agents": int(finite.size),
        "values": [float(v) for v in finite],
    }


def _none(value: float) -> float | None:
    return value if math.isfinite(value) else None


# --- the files ----------------------------------------------------------------------------


def write_report(
    summary: dict, data: dict[str, ConditionData], out: Path, png: bool | None = None
) -> list[Path]:
    """Write the four figures (HTML, and PNG when a browser is present unless ``png`` is
    False), ``agents.csv`` and ``summary.md`` under ``out``; return the paths written."""
    if not any(d.runs for d in data.values()):
        raise ReportError(f"study {summary['study']['name']!r} has no runs in the log yet")
    out.mkdir(parents=True, exist_ok=True)
    use_png = CHROMIUM.exists() if png is None else png
    written = []
    for figure in summary["figures"]:
        written += write_figure(figure, out, use_png)
    written.append(write_csv(data, out / "agents.csv", summary["study"]["id"]))
    written.append(write_markdown(summary, out / "summary.md"))
    return written


def plotly_figure(figure: dict):
    """A plotly figure of one figure's traces: lines with standard-error bars."""
    import plotly.graph_objects as go

    plot = go.Figure()
    for trace in figure["traces"]:
        dashed = trace["series"] in ("baseline", "hand_exploration")
        plot.add_trace(
            go.Scatter(
                x=trace["steps"],
                y=trace["mean"],
                name=f"{trace['condition']}: {trace['label']}",
                mode="lines+markers",
                line={"dash": "dot" if dashed else "solid", "color": _colour(trace["condition"])},
                error_y={"type": "data", "array": trace["stderr"], "visible": True},
            )
        )
    plot.update_layout(
        title=figure["title"],
        xaxis_title=figure["x_label"],
        yaxis_title=figure["y_label"],
        template="plotly_white",
    )
    return plot


def _colour(condition: str) -> str:
    return {"transfer": "#1f77b4", "non-transfer": "#d62728"}.get(condition, "#555555")


def write_figure(figure: dict, out: Path, png: bool) -> list[Path]:
    """``<key>.html`` (plotly.js beside it: works offline) and, with ``png``, ``<key>.png``."""
    plot = plotly_figure(figure)
    html = out / f"{figure['key']}.html"
    plot.write_html(html, include_plotlyjs="directory", full_html=True)
    if not png:
        return [html]
    return [html, screenshot(plot, out / f"{figure['key']}.png")]


def screenshot(plot, path: Path) -> Path:
    """Render ``plot`` to PNG with headless Chromium (a fixed-size page, no mode bar)."""
    width, height = PNG_SIZE
    plot = plot.update_layout(width=width, height=height)
    with tempfile.TemporaryDirectory() as folder:
        page = Path(folder) / "figure.html"
        plot.write_html(
            page,
            include_plotlyjs=True,
            full_html=True,
            config={"displayModeBar": False, "staticPlot": True},
        )
        shot = Path(folder) / "figure.png"
        command = [
            str(CHROMIUM),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            f"--window-size={width},{height}",
            "--virtual-time-budget=5000",
            f"--screenshot={shot}",
            page.as_uri(),
        ]
        result = subprocess.run(command, capture_output=True, timeout=120)
        if result.returncode != 0 or not shot.exists():
            raise ReportError(
                f"chromium could not render {path.name}: "
                f"{result.stderr.decode(errors='replace')[-500:]}"
            )
        shutil.copyfile(shot, path)
    return path


CSV_COLUMNS = ("study_id", "condition", "agent", "run_id", "seed", "step", "absolute_step", *SERIES)


def write_csv(data: dict[str, ConditionData], path: Path, study_id: int) -> Path:
    """Write :func:`csv_rows` to ``path``."""
    with path.open("w", newline="") as handle:
        csv_rows(data, handle, study_id)
    return path


def csv_rows(data: dict[str, ConditionData], handle: TextIO, study_id: int) -> None:
    """One row per agent and evaluation point, empty where the agent has not got there;
    ``agent`` is the agent's number in its condition, ``step`` counts from the evaluated phase."""
    writer = csv.writer(handle)
    writer.writerow(CSV_COLUMNS)
    for condition, d in data.items():
        for row, run in enumerate(d.runs):
            for column, step in enumerate(d.steps):
                values = [_cell(d.series[name][row, column]) for name in SERIES]
                writer.writerow(
                    [
                        study_id,
                        condition,
                        run["index"],
                        run["id"],
                        run["seed"],
                        step,
                        d.offset + step,
                        *values,
                    ]
                )


def _cell(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def write_markdown(summary: dict, path: Path) -> Path:
    """The summary: reward at each evaluation point, areas with Welch's test, half-final times."""
    study = summary["study"]
    text = "\n\n".join(
        [
            f"# Study {study['id']}: {study['name']} ({study['status']})",
            "Evaluation reward per condition, mean ± standard error over agents (n agents); "
            "the transfer condition counted from the step its task variables appear.",
            summary["markdown"]["reward_table"],
            f"Area under the reward curve (trapezoid rule, reward × {stats.AREA_UNIT_STEPS} steps) "
            "per agent, mean ± standard error; the first evaluation step at which the mean reward "
            "reaches half its final value.",
            summary["markdown"]["summary_table"],
            "The figures' data: mean ± standard error over agents at each evaluation step "
            "(T: transfer, over its second phase; N: non-transfer); calls are per interval.",
            figures_table(summary),
        ]
    )
    path.write_text(text + "\n")
    return path


FIGURE_COLUMNS = (
    ("reward", "Fig. 3 reward", 2),
    ("bang_exploration", "Fig. 4 qa(bang, 1) calls", 1),
    ("hand_exploration", "Fig. 5 hand–block exploration calls", 1),
    ("hand_subaction", "Fig. 5 hand–block subaction calls", 1),
    ("dbns", "Fig. 6 DBNs", 1),
)


def figures_table(summary: dict) -> str:
    """Markdown: one row per evaluation step, a column per figure series and condition."""
    traces = {(t["series"], t["condition"]): t for f in summary["figures"] for t in f["traces"]}
    conditions = list(dict.fromkeys(condition for _, condition in traces))
    columns = [
        (series, label, digits, condition)
        for series, label, digits in FIGURE_COLUMNS
        for condition in conditions
        if (series, condition) in traces
    ]
    header = [f"{label} ({condition[0].upper()})" for _, label, _, condition in columns]
    steps = sorted({step for t in traces.values() for step in t["steps"]})
    lines = ["| step | " + " | ".join(header) + " |", "|---:|" + "---:|" * len(columns)]
    for step in steps:
        cells = [
            _trace_cell(traces[(series, condition)], step, digits)
            for series, _, digits, condition in columns
        ]
        lines.append(f"| {step} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _trace_cell(trace: dict, step: int, digits: int) -> str:
    if step not in trace["steps"]:
        return "—"
    i = trace["steps"].index(step)
    mean, stderr = trace["mean"][i], trace["stderr"][i]
    return stats.format_mean(
        math.nan if mean is None else mean, math.nan if stderr is None else stderr, digits
    )
