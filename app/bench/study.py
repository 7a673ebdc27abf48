"""Benchmark of a study's scaling: agents per minute against workers, on the process pool and on
a local two-node Ray cluster (``ray.cluster_utils.Cluster``), the same study each time.

    qlap bench study [--agents 4] [--steps 20000] [--episodes 10] [--json]

Each setting runs the non-transfer condition of one study (its own name, the same config) in a
temporary log, timed from start to the last row written; the numbers of every setting are
checked equal (they must be: the same seeds on every backend).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def _numbers(path: Path, name: str) -> list:
    from app import db
    from app.studies import study

    log = db.connect(path, readonly=True)
    try:
        record = study.find_study(path, name)
        # the run's name without the study's: "<study>/<condition>/<index>"
        return [
            (r["name"].split("/", 1)[1], r["step"], r["mean_reward"])
            for r in log.query(
                "select r.name, e.step, e.mean_reward from evaluations e join runs r "
                "on e.run_id = r.id where r.study_id = ? order by r.name, e.step",
                [record.id],
            )
        ]
    finally:
        log.close()


def measure(agents: int, steps: int, episodes: int) -> dict:
    from app.settings import Settings
    from app.studies import experiment

    config = experiment.StudyConfig(
        agents=agents,
        steps=steps,
        conditions=("non-transfer",),
        evaluate_every=steps // 2,
        episodes=episodes,
        checkpoint_every=steps // 2,
    )
    results = []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.db"
        settings = Settings().with_db(path)
        settings_list = [("process", 1), ("process", 2), ("ray-2-nodes", 2)]
        for backend, workers in settings_list:
            name = f"{backend}-{workers}"
            record = experiment.open_study(path, config, name)
            started = time.perf_counter()
            if backend == "process":
                experiment.run_study(record, settings, workers=workers)
            else:
                from ray.cluster_utils import Cluster

                cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
                cluster.add_node(num_cpus=1)
                cluster.wait_for_nodes()
                try:
                    started = time.perf_counter()
                    experiment.run_study(
                        record, settings, workers=2, backend="ray", ray_address=cluster.address
                    )
                finally:
                    cluster.shutdown()
            seconds = time.perf_counter() - started
            results.append(
                {
                    "backend": backend,
                    "workers": workers,
                    "seconds": round(seconds, 1),
                    "agents_per_minute": round(60 * agents / seconds, 2),
                }
            )
        reference = _numbers(path, "process-1")
        same = all(_numbers(path, f"{b}-{w}") == reference for b, w in settings_list)
    return {
        "agents": agents,
        "steps": steps,
        "episodes": episodes,
        "same_numbers": same,
        "runs": results,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=4)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.agents < 1 or args.steps < 2 or args.steps % 2 or args.episodes < 1:
        parser.error("--agents and --episodes at least 1, --steps even and at least 2")
    result = measure(args.agents, args.steps, args.episodes)
    if args.json:
        print(json.dumps(result))
        return 0
    for run in result["runs"]:
        print(
            f"{run['backend']:12s} workers {run['workers']}: {run['seconds']:7.1f} s, "
            f"{run['agents_per_minute']:.2f} agents/min"
        )
    print(f"same numbers on every backend: {result['same_numbers']}")
    return 0 if result["same_numbers"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
