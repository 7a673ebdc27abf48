"""Benchmark of the recorded scene: what recording every step costs a run.

The same run (seed, steps, no evaluation, no 3D view, logged every ``--log-every`` steps) by
the worker with and without the scene record, alternating (each first in every other pair),
``--repeats`` times each, in this one process.  Reported: steps per wall second and per CPU
second of each (medians), the record's cost in percent, and its size in the log: bytes per
step and per 150 000 steps (the paper's run), from the ``scene_chunks`` rows.

    qlap bench scene                       # the numbers in docs/dashboard.md
    qlap bench scene --steps 5000 --repeats 1    # quick
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from app import db as runlog
from app.db import RunLog
from app.runs.loop import RunConfig
from app.runs.worker import WorkerSpec, run_worker

PAPER_STEPS = 150_000


def timed_run(config: RunConfig, folder: Path, log_every: int, record: bool) -> dict:
    """One worker run; its rates and the size of its scene record."""
    path = folder / f"bench-{time.monotonic_ns()}.db"
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.close()
    spec = WorkerSpec(run_id, str(path), config, log_every=log_every, record=record)
    cpu = time.process_time()
    status = run_worker(spec)
    cpu = time.process_time() - cpu
    database = runlog.connect(path, readonly=True)
    try:
        row = runlog.get_run(database, run_id)
        chunks, size = database.execute(
            "select count(*), coalesce(sum(length(poses) + length(focus) + 24), 0) "
            "from scene_chunks where run_id = ?",
            [run_id],
        ).fetchone()
    finally:
        database.close()
    assert status == "finished", row["error"]
    seconds = row["finished_at"] - row["started_at"]
    return {
        "steps_per_second": config.steps / seconds,
        "steps_per_cpu_second": config.steps / cpu,
        "scene_chunks": int(chunks),
        "scene_bytes": int(size),
    }


def summary(results: dict[str, list[dict]], steps: int) -> dict:
    """Medians, the record's cost in percent, and its bytes per step and per 150 000 steps."""
    out: dict = {"steps": steps}
    for measure in ("steps_per_second", "steps_per_cpu_second"):
        plain = statistics.median(r[measure] for r in results["plain"])
        recorded = statistics.median(r[measure] for r in results["recorded"])
        out[f"plain_{measure}"] = round(plain, 1)
        out[f"recorded_{measure}"] = round(recorded, 1)
        out[f"recorded_vs_plain_percent_{measure}"] = round(100 * (recorded / plain - 1), 2)
    per_step = statistics.median(r["scene_bytes"] for r in results["recorded"]) / (steps + 1)
    out["scene_bytes_per_step"] = round(per_step, 2)
    out["scene_megabytes_per_150000_steps"] = round(per_step * PAPER_STEPS / 1e6, 2)
    out["runs"] = results
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--log-every", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    config = RunConfig(seed=args.seed, steps=args.steps, evaluate_every=None, checkpoint_every=None)
    results: dict[str, list[dict]] = {"plain": [], "recorded": []}
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats):
            pair = (("plain", False), ("recorded", True))
            for kind, record in pair if repeat % 2 == 0 else pair[::-1]:  # neither always first
                results[kind].append(timed_run(config, Path(folder), args.log_every, record))
                print(json.dumps({kind: results[kind][-1]}), flush=True)
    print(json.dumps(summary(results, args.steps), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
