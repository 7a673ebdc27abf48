"""A study on a real two-node Ray cluster (``ray.cluster_utils.Cluster``): the same numbers as
the process pool, no worker process ever opens the log, and a worker killed mid-study is
survived with nothing lost (app/studies/experiment.py, sink.py, store.py)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from app import db
from app.settings import Settings
from app.studies import experiment, study

ray = pytest.importorskip("ray")

CONFIG = experiment.StudyConfig(
    agents=1, steps=4000, evaluate_every=1000, episodes=2, checkpoint_every=1000, seed=5
)


def _numbers(path: Path, name: str) -> tuple[list, list]:
    log = db.connect(path, readonly=True)
    try:
        record = study.find_study(path, name)
        evaluations = [
            (r["condition"], r["step"], r["mean_reward"], r["success_rate"])
            for r in log.query(
                "select r.condition, e.step, e.mean_reward, e.success_rate from evaluations e "
                "join runs r on e.run_id = r.id where r.study_id = ? order by r.condition, e.step",
                [record.id],
            )
        ]
        metrics = [
            (r["condition"], r["step"], r["dbns"], r["landmarks_total"], r["calls_total"])
            for r in log.query(
                "select r.condition, m.step, m.dbns, m.landmarks_total, m.calls_total from "
                "metrics m join runs r on m.run_id = r.id where r.study_id = ? "
                "order by r.condition, m.step",
                [record.id],
            )
        ]
        return evaluations, metrics
    finally:
        log.close()


def _holders(path: Path) -> set[int]:
    """The processes other than this one with the log (or its WAL files) open."""
    names = {str(path), f"{path}-wal", f"{path}-shm"}
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            targets = {os.readlink(fd) for fd in (entry / "fd").iterdir()}
        except OSError:
            continue
        if targets & names:
            found.add(int(entry.name))
    return found


def _agent_workers() -> list[int]:
    """Ray worker processes running an agent (Ray titles them after the task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if b"ray::_run_agent_on_ray" in command:
            pids.append(int(entry.name))
    return pids


def _max_step(path: Path, name: str) -> int:
    log = db.connect(path, readonly=True)
    try:
        record = study.find_study(path, name)
        steps = [r["step"] or 0 for r in db.list_runs(log, record.id)]
        return max(steps, default=0)
    finally:
        log.close()


@pytest.mark.slow
@pytest.mark.timeout(900)  # two studies and a Ray cluster of two nodes on a 2-core machine
def test_a_study_on_two_nodes_equals_the_process_pool_and_survives_a_killed_worker(tmp_path):
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to see which processes hold the log")
    from ray.cluster_utils import Cluster

    path = tmp_path / "qlap.db"
    settings = Settings().with_db(path)
    local = experiment.open_study(path, CONFIG, "local")
    experiment.run_study(local, settings, workers=2)

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    holders: set[int] = set()
    killed: list[int] = []

    def on_poll() -> None:
        holders.update(_holders(path))
        if not killed and _max_step(path, "cluster") >= 1500:
            workers = _agent_workers()
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                killed.append(workers[0])

    try:
        record = experiment.open_study(path, CONFIG, "cluster")
        outcomes = experiment.run_study(
            record,
            settings,
            workers=2,
            backend="ray",
            on_poll=on_poll,
            ray_address=cluster.address,
            store=str(tmp_path / "shared-checkpoints"),
        )
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()
    assert killed, "no agent's worker was found to kill"
    assert [o["status"] for o in outcomes] == ["finished", "finished"]
    assert holders == set(), f"processes other than the driver opened the log: {holders}"
    assert study.find_study(path, "cluster").status == "finished"
    assert _numbers(path, "cluster") == _numbers(path, "local")
    evaluations, _ = _numbers(path, "cluster")
    assert [(c, s) for c, s, *_ in evaluations] == [
        ("non-transfer", 1000),
        ("non-transfer", 2000),
        ("non-transfer", 3000),
        ("non-transfer", 4000),
        ("transfer", 5000),
        ("transfer", 6000),
        ("transfer", 7000),
        ("transfer", 8000),
    ]


def test_an_agents_task_carries_no_path_to_the_log(tmp_path):
    settings = Settings().with_db(tmp_path / "secret-log.db")
    tasks = experiment.tasks_of(1, "s", CONFIG, settings, str(tmp_path / "store"))
    import pickle

    assert all(b"secret-log" not in pickle.dumps(task) for task in tasks)
