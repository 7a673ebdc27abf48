"""Benchmark of QLAP's model layer alone on a recorded babbling trace.

    qlap bench model [--trace out/trace.npz] [--steps 50000] [--memory]

Replays a trace recorded by ``app/bench/record_trace.py`` (recorded first if missing, seed 0,
50 000 steps) into a fresh ``qlap.model.Model`` with the learning step every 2 000 steps, on
one process, so the physics is not counted.  Times are CPU time of the process (the
machine may be shared).  Prints steps/s over the whole run, the per-step
path alone, the learning steps alone, and with ``--memory`` the traced Python memory of the
model every 10 000 steps (a second pass under ``tracemalloc``).
"""

from __future__ import annotations

import argparse
import json
import time
import tracemalloc
from pathlib import Path

from app.commands.inspect import learning_step, load_trace, record_trace
from qlap.model import Model
from qlap.params import Params


def replay(path: Path, steps: int, params: Params, memory_every: int | None = None) -> dict:
    """Run the model over the trace; timings (and memory samples) as a dict."""
    variables, readings, motors, motor_names = load_trace(path)
    names = [v.name for v in variables]
    steps = min(steps, len(motors))
    stream = [
        (
            dict(zip(names, readings[i].tolist(), strict=True)),
            dict(zip(motor_names, motors[i].tolist(), strict=True)),
        )
        for i in range(steps)
    ]
    model = Model(variables, params)
    step_seconds = learn_seconds = 0.0
    memory = []
    if memory_every:
        tracemalloc.start()
    for t, (reading, command) in enumerate(stream, start=1):
        start = time.process_time()
        model.sense(t, reading)
        model.act(t, command)
        middle = time.process_time()
        if t % params.learning_period == 0:
            learning_step(model, t)
        learn_seconds += time.process_time() - middle
        step_seconds += middle - start
        if memory_every and t % memory_every == 0:
            memory.append(
                {
                    "step": t,
                    "traced_mib": round(tracemalloc.get_traced_memory()[0] / 2**20, 1),
                    "dbns": len(model.dbns),
                    "open_trials": len(model.trials.open),
                }
            )
    if memory_every:
        tracemalloc.stop()
    total = step_seconds + learn_seconds
    return {
        "steps": steps,
        "steps_per_second": round(steps / total),
        "seconds": round(total, 2),
        "step_path_steps_per_second": round(steps / step_seconds),
        "learning_seconds": round(learn_seconds, 2),
        "dbns": len(model.dbns),
        "landmarks": sum(len(v) for v in model.landmarks().values()),
        "memory": memory,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trace", type=Path, default=Path("out/trace.npz"))
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--memory", action="store_true", help="also sample memory (slower pass)")
    args = parser.parse_args(argv)
    if not args.trace.exists():
        args.trace.parent.mkdir(parents=True, exist_ok=True)
        record_trace(args.trace, 0, args.steps, Params())
    result = replay(args.trace, args.steps, Params())
    if args.memory:
        result["memory"] = replay(args.trace, args.steps, Params(), memory_every=10_000)["memory"]
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
