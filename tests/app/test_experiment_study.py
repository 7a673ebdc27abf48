"""The experiment through the CLI (app/studies/experiment.py, `qlap experiment`, `qlap report`): a
tiny study lands in the log, its report agrees with the log, the same seed gives the same numbers,
and a study killed midway resumes to the same result (§9)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app import db
from app.cli import main
from app.settings import Settings
from app.studies import study
from app.studies.experiment import StudyConfig, StudyError, agent_seed, run_config

TINY = [
    "--agents",
    "2",
    "--steps",
    "3000",
    "--evaluate-every",
    "1000",
    "--checkpoint-every",
    "500",
    "--episodes",
    "2",
    "--workers",
    "2",
    "--seed",
    "7",
    "--no-progress",
]


def run_cli(db_path: Path, *extra: str) -> int:
    return main(["experiment", *TINY, "--db", str(db_path), *extra])


def numbers(db_path: Path, name: str) -> dict:
    """What a study computed, per (condition, agent): evaluations and learning metrics."""
    log = db.connect(db_path, readonly=True)
    out = {}
    for run in log.query(
        "select r.id, r.name, r.condition from runs r join studies s "
        "on r.study_id = s.id where s.name = ?",
        [name],
    ):
        key = (run["condition"], run["name"].rsplit("/", 1)[-1])
        out[key] = {
            "evaluations": [
                tuple(r.values())
                for r in log.query(
                    "select step, mean_reward, success_rate, baseline_mean_reward from evaluations "
                    "where run_id = ? order by step",
                    [run["id"]],
                )
            ],
            "metrics": [
                tuple(r.values())
                for r in log.query(
                    "select step, dbns, plans, actions_open, actions_closed, landmarks_total, "
                    "landmarks, calls_total from metrics where run_id = ? order by step",
                    [run["id"]],
                )
            ],
        }
    log.close()
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One uninterrupted tiny study: 2 + 2 agents, 3000 steps a phase, 2 episodes."""
    db_path = tmp_path_factory.mktemp("study") / "qlap.db"
    assert run_cli(db_path, "--name", "tiny") == 0
    return db_path


def test_agents_get_distinct_seeds_derived_from_the_study_seed():
    seeds = {agent_seed(7, c, i) for c in ("transfer", "non-transfer") for i in range(20)}
    assert len(seeds) == 40
    assert agent_seed(7, "transfer", 3) == agent_seed(7, "transfer", 3)
    assert agent_seed(7, "transfer", 3) != agent_seed(8, "transfer", 3)


def test_conditions_are_the_papers():
    config = StudyConfig(steps=150_000)
    plain, transfer = run_config(config, "non-transfer", 0), run_config(config, "transfer", 0)
    assert (plain.steps, plain.hidden, plain.reveal_at) == (150_000, (), None)
    assert (transfer.steps, transfer.hidden) == (300_000, ("bang", "z_f"))
    assert transfer.reveal_at == 150_000
    assert transfer.evaluate_after == 150_000 and plain.evaluate_after == 0
    assert plain.episode_end == transfer.episode_end == "task"
    moved = StudyConfig(steps=150_000, episode_end="moved")
    assert run_config(moved, "transfer", 0).episode_end == "moved"
    # a study logged before the option existed reads as the rule it used
    old = {k: v for k, v in config.to_dict().items() if k != "episode_end"}
    assert StudyConfig.from_dict(old).episode_end == "task"
    with pytest.raises(StudyError, match="episode_end must be one of task, moved, not 'x'"):
        StudyConfig(episode_end="x")


def test_agent_i_of_both_conditions_is_evaluated_on_the_same_episodes():
    config = StudyConfig(steps=150_000)
    plain, transfer = run_config(config, "non-transfer", 3), run_config(config, "transfer", 3)
    assert plain.seed != transfer.seed
    assert plain.evaluation_seed == transfer.evaluation_seed
    assert plain.evaluation_seed != run_config(config, "non-transfer", 4).evaluation_seed


def test_paired_agents_share_their_babbling_baseline(tiny):
    by_agent = {}
    for (condition, agent), got in numbers(tiny, "tiny").items():
        by_agent.setdefault(agent, {})[condition] = {e[3] for e in got["evaluations"]}
    for agent, baselines in by_agent.items():
        assert len(baselines["transfer"]) == 1  # computed once per run
        assert baselines["transfer"] == baselines["non-transfer"], agent


def test_tiny_study_lands_in_the_log(tiny):
    record = study.find_study(tiny, "tiny")
    assert record.status == "finished"
    log = db.connect(tiny, readonly=True)
    runs = db.list_runs(log, record.id)
    assert (
        sorted((r["condition"], r["status"], r["step"]) for r in runs)
        == [("non-transfer", "finished", 3000)] * 2 + [("transfer", "finished", 6000)] * 2
    )
    steps = {
        r["condition"]: [e["step"] for e in db.rows_of(log, "evaluations", r["id"])] for r in runs
    }
    log.close()
    # The transfer condition is evaluated over its second phase only.
    assert steps == {"non-transfer": [1000, 2000, 3000], "transfer": [4000, 5000, 6000]}


def test_every_agent_of_a_study_records_its_scene(tiny):
    from app.runs.record import read_scene, scene_range

    record = study.find_study(tiny, "tiny")
    log = db.connect(tiny, readonly=True)
    spans = sorted(
        (r["condition"], scene_range(log, r["id"])) for r in db.list_runs(log, record.id)
    )
    first = read_scene(log, db.list_runs(log, record.id)[0]["id"], start=0, count=1)
    log.close()
    assert spans == [("non-transfer", (0, 3000))] * 2 + [("transfer", (0, 6000))] * 2
    assert first["flags"] == [2]  # the first block is new


def test_report_files_agree_with_the_log(tiny, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", "tiny", "--db", str(tiny), "--out", str(out), "--no-png"]) == 0
    assert "| condition | agents | area under reward curve" in capsys.readouterr().out
    from app.studies.report import FIGURES

    for figure in FIGURES:  # each figure's page carries its title (JSON-escaped by plotly)
        page = (out / f"{figure.key}.html").read_text(encoding="utf-8")
        assert json.dumps(figure.title)[1:-1] in page, figure.key
    assert [f.key for f in FIGURES] == [
        "fig3_reward",
        "fig4_bang_calls",
        "fig5_hand_block_calls",
        "fig6_dbns",
    ]
    assert "| condition | agents | area under reward curve" in (out / "summary.md").read_text()
    rows = list(csv.DictReader((out / "agents.csv").open()))
    assert len(rows) == 12
    log = db.connect(tiny, readonly=True)
    for row in rows:
        evaluation = next(
            log.query(
                "select mean_reward from evaluations where run_id = ? and step = ?",
                [int(row["run_id"]), int(row["absolute_step"])],
            )
        )
        metric = next(
            log.query(
                "select dbns from metrics where run_id = ? and step = ?",
                [int(row["run_id"]), int(row["absolute_step"])],
            )
        )
        assert float(row["reward"]) == evaluation["mean_reward"]
        assert float(row["dbns"]) == metric["dbns"]
    log.close()


def test_the_same_seed_reproduces_the_same_numbers(tiny):
    assert run_cli(tiny, "--name", "again") == 0
    first, second = numbers(tiny, "tiny"), numbers(tiny, "again")
    assert len(first) == 4 and first == second
    # ... and the agents, with seeds of their own, differ from each other.
    assert first[("non-transfer", "0")]["metrics"] != first[("non-transfer", "1")]["metrics"]


@pytest.mark.slow
def test_a_killed_study_resumes_to_the_same_result(tiny):
    command = [
        sys.executable,
        "-m",
        "app.cli",
        "experiment",
        *TINY,
        "--db",
        str(tiny),
        "--name",
        "killed",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    progressed = _wait_for(lambda: _max_step(tiny, "killed") >= 1500, timeout=120)
    process.send_signal(signal.SIGKILL)
    process.wait()
    killed_at = time.time()
    assert progressed, "the study never got going"
    record = study.find_study(tiny, "killed")
    # The workers leave too (no orphans), whether running an agent or idle.
    pids = {r["pid"] for r in _runs(tiny, record.id) if r["pid"]}
    assert _wait_for(lambda: not any(_alive(p) for p in pids), timeout=10)
    unfinished = [r for r in _runs(tiny, record.id) if r["status"] != "finished"]
    assert unfinished, "the study finished before it was killed; make TINY longer"
    saved = _checkpoints(Settings().with_db(tiny).checkpoint_root, unfinished)
    assert saved, "no unfinished agent had a checkpoint to resume from"
    # the newest acknowledged checkpoint, and at most one newer the log had not caught up with
    assert len(saved) <= 2 * len(unfinished), "each run keeps only its newest checkpoints"
    assert run_cli(tiny, "--name", "killed") == 0
    # Resumed, not restarted: rows logged before the checkpoint were not logged again.
    assert _rows_before(tiny, [r["id"] for r in unfinished], killed_at) > 0
    assert study.find_study(tiny, "killed").status == "finished"
    assert numbers(tiny, "killed") == numbers(tiny, "tiny")


def test_a_name_taken_by_another_config_is_refused(tiny, capsys):
    assert main(["experiment", *TINY, "--db", str(tiny), "--name", "tiny", "--agents", "3"]) == 2
    assert "exists with another config" in capsys.readouterr().err


def _rows_before(db_path: Path, run_ids: list[int], moment: float) -> int:
    log = db.connect(db_path, readonly=True)
    marks = ",".join("?" * len(run_ids))
    row = next(
        log.query(
            f"select count(*) as n from metrics where run_id in ({marks}) and wall_time < ?",
            [*run_ids, moment],
        )
    )
    log.close()
    return row["n"]


def _checkpoints(root: Path, runs: list[dict]) -> dict[Path, int]:
    """The agent checkpoints of these runs, with their modification times."""
    files = [p for r in runs for p in (root / f"run-{r['id']}").glob("step-*.npz")]
    return {p: p.stat().st_mtime_ns for p in files}


def _wait_for(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return False


def _runs(db_path: Path, study_id: int) -> list[dict]:
    log = db.connect(db_path, readonly=True)
    try:
        return db.list_runs(log, study_id)
    finally:
        log.close()


def _max_step(db_path: Path, name: str) -> int:
    try:
        record = study.find_study(db_path, name)
    except study.StudyNotFound:
        return 0
    return max((r["step"] or 0 for r in _runs(db_path, record.id)), default=0)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_set_changes_the_study_config_and_a_bad_one_is_refused(tiny, capsys):
    # the same name with other parameters is another config
    assert (
        main(
            [
                "experiment",
                *TINY,
                "--db",
                str(tiny),
                "--name",
                "tiny",
                "--set",
                "rest_ends_wait=false",
            ]
        )
        == 2
    )
    assert "exists with another config" in capsys.readouterr().err
    assert (
        main(
            [
                "experiment",
                *TINY,
                "--db",
                str(tiny),
                "--name",
                "other",
                "--set",
                "action_choice=greedy",
            ]
        )
        == 2
    )
    assert "action_choice must be one of 'random', 'iac', not 'greedy'" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_ends_a_study_promptly_even_in_a_long_evaluation(tmp_path):
    """An evaluation of 2 000 episodes takes minutes; a stop cuts it short (finding 11)."""
    path = tmp_path / "qlap.db"
    command = [
        sys.executable,
        "-m",
        "app.cli",
        "experiment",
        "--agents",
        "1",
        "--conditions",
        "non-transfer",
        "--steps",
        "600",
        "--evaluate-every",
        "300",
        "--checkpoint-every",
        "300",
        "--episodes",
        "2000",
        "--workers",
        "1",
        "--no-progress",
        "--db",
        str(path),
        "--name",
        "long",
    ]
    environment = {**os.environ, "QLAP_LOG_EVERY": "100"}
    process = subprocess.Popen(
        command, env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        # the row of step 200 is logged: the agent is within 100 steps of its first evaluation
        assert _wait_for(lambda: _max_step(path, "long") >= 200, timeout=120)
        time.sleep(0.5)  # aim into the evaluation (it lasts minutes); any moment will do
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=120)
    finally:
        process.kill()
    record = study.find_study(path, "long")
    assert record.status == "interrupted"
    [run] = _runs(path, record.id)
    assert run["status"] == "interrupted"
    # the evaluation was cut short, not run to its end: none is logged (an agent that could
    # not be interrupted finishes it, logs it, and only then stops)
    log = db.connect(path, readonly=True)
    try:
        assert list(log.query("select step from evaluations where run_id = ?", [run["id"]])) == []
    finally:
        log.close()
