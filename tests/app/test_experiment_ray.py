"""The Ray backend (app/studies/experiment.py): the tiny study on a local ``ray.init()`` gives the
same numbers as the local process pool (skipped when Ray is not installed)."""

import pytest

from app import db
from app.cli import main

pytest.importorskip("ray")

TINY = [
    "--agents",
    "1",
    "--steps",
    "1000",
    "--evaluate-every",
    "500",
    "--checkpoint-every",
    "500",
    "--episodes",
    "2",
    "--workers",
    "2",
    "--seed",
    "5",
    "--no-progress",
]


def evaluations(db_path, name):
    log = db.connect(db_path, readonly=True)
    rows = list(
        log.query(
            "select r.condition, e.step, e.mean_reward, e.success_rate from evaluations e "
            "join runs r on e.run_id = r.id join studies s on r.study_id = s.id "
            "where s.name = ? order by r.condition, e.step",
            [name],
        )
    )
    metrics = list(
        log.query(
            "select r.condition, m.step, m.dbns, m.landmarks_total, m.calls_total from metrics m "
            "join runs r on m.run_id = r.id join studies s on r.study_id = s.id "
            "where s.name = ? order by r.condition, m.step",
            [name],
        )
    )
    log.close()
    return rows, metrics


@pytest.mark.slow
def test_ray_runs_the_tiny_study_like_the_process_pool(tmp_path):
    path = tmp_path / "qlap.db"
    assert main(["experiment", *TINY, "--db", str(path), "--name", "ray", "--backend", "ray"]) == 0
    assert main(["experiment", *TINY, "--db", str(path), "--name", "local"]) == 0
    on_ray, local = evaluations(path, "ray"), evaluations(path, "local")
    assert [r["step"] for r in on_ray[0]] == [500, 1000, 1500, 2000]
    assert on_ray == local
