"""The report of a study (app/studies/report.py, app/studies/study.py) on a log written by hand: the
curves, the CSV and the summary table carry exactly the logged numbers (§9)."""

import csv
import math

import pytest

from app import db
from app.studies import report, study
from app.studies.experiment import StudyConfig, open_study
from tests.app.test_run_log import EVALUATION, SNAPSHOT

CONFIG = StudyConfig(agents=2, steps=20_000, evaluate_every=10_000, episodes=2)


def calls(bang, x_rl, y_tb):
    """A ``calls_total`` mapping: qa(bang, true), two hand-block actions and one other."""
    return {
        "qa(bang, 1)": {"exploration": bang, "subaction": 0},
        "qa(x_rl, (0, +∞))": {"exploration": x_rl[0], "subaction": x_rl[1]},
        "qa(y_tb, 0.5)": {"exploration": y_tb[0], "subaction": y_tb[1]},
        "qa(h_x, (0, +∞))": {"exploration": 100, "subaction": 100},
    }


@pytest.fixture
def logged(tmp_path):
    """A study of 2 + 2 agents with metrics and evaluations at known steps."""
    path = tmp_path / "qlap.db"
    record = open_study(path, CONFIG, "hand-made")
    log = db.RunLog(path)
    rewards = {
        ("non-transfer", 0): (1.0, 3.0),
        ("non-transfer", 1): (3.0, 5.0),
        ("transfer", 0): (5.0, 7.0),
        ("transfer", 1): (7.0, 9.0),
    }
    for (condition, index), (first, second) in rewards.items():
        run = log.create_run(
            {"seed": 40 + index},
            name=f"hand-made/{condition}/{index}",
            study_id=record.id,
            condition=condition,
        )
        offset = 20_000 if condition == "transfer" else 0
        if condition == "transfer":
            log.log_metrics(
                run,
                {**SNAPSHOT, "step": 20_000, "dbns": 7, "calls_total": calls(0, (40, 5), (10, 5))},
            )
        log.log_metrics(
            run,
            {
                **SNAPSHOT,
                "step": offset + 10_000,
                "dbns": 9 + index,
                "calls_total": calls(4, (10, 2), (1, 3)),
            },
        )
        log.log_metrics(run, {**SNAPSHOT, "step": offset + 10_500, "dbns": 99, "calls_total": {}})
        log.log_metrics(
            run,
            {
                **SNAPSHOT,
                "step": offset + 20_000,
                "dbns": 12,
                "calls_total": calls(10, (12, 10), (1, 5)),
            },
        )
        log.log_evaluation(
            run,
            offset + 10_000,
            {**EVALUATION, "mean_reward": first, "baseline_mean_reward": -3.0, "success_rate": 0.5},
        )
        log.log_evaluation(
            run,
            offset + 20_000,
            {
                **EVALUATION,
                "mean_reward": second,
                "baseline_mean_reward": -2.0,
                "success_rate": 1.0,
            },
        )
    log.close()
    return path, study.find_study(path, "hand-made")


def test_study_data_reads_each_series_at_the_evaluation_points(logged):
    path, record = logged
    data = study.study_data(path, record)
    assert list(data) == ["transfer", "non-transfer"]
    plain, transfer = data["non-transfer"], data["transfer"]
    assert plain.steps == (10_000, 20_000) and transfer.offset == 20_000
    assert plain.series["reward"].tolist() == [[1.0, 3.0], [3.0, 5.0]]
    assert plain.series["bang_exploration"].tolist() == [[4.0, 6.0], [4.0, 6.0]]
    assert plain.series["hand_exploration"].tolist() == [[11.0, 2.0], [11.0, 2.0]]
    assert plain.series["hand_subaction"].tolist() == [[5.0, 10.0], [5.0, 10.0]]
    assert plain.series["dbns"].tolist() == [[9.0, 12.0], [10.0, 12.0]]
    # Transfer intervals start from the counts at the step the variables appear.
    assert transfer.series["hand_exploration"].tolist()[0] == [11.0 - 50.0, 2.0]
    assert transfer.series["bang_exploration"].tolist()[0] == [4.0, 6.0]
    assert [r["seed"] for r in plain.runs] == [40, 41]


def test_summary_gives_mean_stderr_areas_and_welch(logged):
    path, record = logged
    summary = report.study_summary(record, study.study_data(path, record))
    assert summary["summary"]["areas"]["non-transfer"]["values"] == [2.0, 4.0]
    assert summary["summary"]["areas"]["transfer"]["mean"] == 7.0
    welch = summary["summary"]["welch"]
    assert welch["statistic"] == pytest.approx(4 / math.sqrt(2))
    assert welch["degrees_of_freedom"] == pytest.approx(2.0)
    assert welch["p_value"] == pytest.approx(0.10557280900008412)
    assert summary["summary"]["half_final_step"] == {"transfer": 10_000, "non-transfer": 10_000}
    # Gains over the babbling baseline (-3 then -2): non-transfer (4, 5) and (6, 7).
    assert summary["summary"]["gain_areas"]["non-transfer"]["values"] == [4.5, 6.5]
    assert summary["summary"]["gain_areas"]["transfer"]["mean"] == 9.5
    assert summary["summary"]["gain_welch"]["statistic"] == pytest.approx(4 / math.sqrt(2))
    fig3 = summary["figures"][0]
    reward = [t for t in fig3["traces"] if t["series"] == "reward"]
    assert [(t["condition"], t["mean"], t["stderr"]) for t in reward] == [
        ("transfer", [6.0, 8.0], [1.0, 1.0]),
        ("non-transfer", [2.0, 4.0], [1.0, 1.0]),
    ]


def test_report_files_carry_the_logged_numbers(logged, tmp_path):
    path, record = logged
    data = study.study_data(path, record)
    out = tmp_path / "report"
    written = report.write_report(report.study_summary(record, data), data, out, png=False)
    names = sorted(p.name for p in written)
    assert names == [
        "agents.csv",
        "fig3_reward.html",
        "fig4_bang_calls.html",
        "fig5_hand_block_calls.html",
        "fig6_dbns.html",
        "summary.md",
    ]
    assert (out / "plotly.min.js").exists()
    rows = list(csv.DictReader((out / "agents.csv").open()))
    assert len(rows) == 8
    row = next(
        r
        for r in rows
        if r["condition"] == "transfer" and r["agent"] == "1" and r["step"] == "20000"
    )
    assert (row["absolute_step"], row["reward"], row["dbns"]) == ("40000", "9.0", "12.0")
    text = (out / "summary.md").read_text()
    assert "| 10000 | 6.00 ± 1.00 (n=2) | 2.00 ± 1.00 (n=2) |" in text
    assert "| transfer | 2 | 7.00 ± 1.00 | 8.00 ± 1.00 | 10000 |" in text
    assert "t = 2.828, df = 2.0, p = 0.1056" in text
    assert (
        "Gain over each agent's own babbling baseline (area under reward − baseline, reward "
        "× 10000 steps): transfer 9.50 ± 1.00; non-transfer 5.50 ± 1.00. Welch's t-test on "
        "the gain, transfer vs non-transfer: t = 2.828, df = 2.0, p = 0.1056."
    ) in text
    # The figures' data: transfer (T) then non-transfer (N) for each series, at each step.
    assert (
        "| 20000 | 8.00 ± 1.00 | 4.00 ± 1.00 | 6.0 ± 0.0 | 6.0 ± 0.0 | 2.0 ± 0.0 "
        "| 2.0 ± 0.0 | 10.0 ± 0.0 | 10.0 ± 0.0 | 12.0 ± 0.0 | 12.0 ± 0.0 |"
    ) in text
    assert (
        "| 10000 | 6.00 ± 1.00 | 2.00 ± 1.00 | 4.0 ± 0.0 | 4.0 ± 0.0 | -39.0 ± 0.0 "
        "| 11.0 ± 0.0 | -5.0 ± 0.0 | 5.0 ± 0.0 | 9.5 ± 0.5 | 9.5 ± 0.5 |"
    ) in text


@pytest.mark.skipif(not report.CHROMIUM.exists(), reason="needs /usr/bin/chromium")
def test_png_figures_are_rendered_by_chromium(logged, tmp_path):
    path, record = logged
    data = study.study_data(path, record)
    figure = report.study_summary(record, data)["figures"][3]
    files = report.write_figure(figure, tmp_path, png=True)
    png = files[1].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_a_study_without_runs_has_no_report(tmp_path):
    path = tmp_path / "qlap.db"
    record = open_study(path, CONFIG, "empty")
    data = study.study_data(path, record)
    with pytest.raises(report.ReportError, match="no runs"):
        report.write_report(report.study_summary(record, data), data, tmp_path / "r")
