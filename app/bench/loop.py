"""Benchmark of the whole loop: world + agent, no evaluation, no checkpoints.

Reports steps per second averaged over the run, resident memory at 50 000 and at the last step,
and where the time goes: the world's step, the agent's ordinary steps, and its learning steps
(every ``learning_period``).  One process, one core.

    qlap bench loop --steps 150000 --seed 0 [--json] [--profile 20000]
        [--memory-every 50000] [--hidden bang,z_f --reveal-at 150000] [--set NAME=VALUE ...]

``--profile N`` instead runs N steps under cProfile and prints the 25 most expensive functions;
``--set`` overrides ``Params`` fields as ``qlap run --set`` does (a named variant's cost);
``--memory-every N`` adds a ``trajectory``: resident memory, DBNs, plans and landmarks every N
steps (for runs longer than the paper's, where memory must stay bounded); ``--hidden`` and
``--reveal-at`` hide world variables and reveal them after a step, as ``qlap run`` does (the
transfer condition).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import resource
import time
from pathlib import Path

from app.cli import CommandError, add_set_argument, parse_overrides


def resident_megabytes() -> float:
    """Current resident set size of this process (Linux ``/proc``), in MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def peak_megabytes() -> float:
    """Peak resident set size so far, in MiB (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(
    steps: int,
    seed: int,
    checkpoints: tuple[int, ...] = (50_000,),
    params=None,
    memory_every: int = 0,
    hidden: tuple[str, ...] = (),
    reveal_at: int | None = None,
) -> dict:
    """Run ``steps`` steps of world + agent; timings, memory and the agent's final counts."""
    from qlap.agent import Agent
    from sim import World

    world = World(seed=seed, hidden=hidden)
    reading = world.reset(seed=seed)
    agent = Agent(world.variables, params, seed=seed)
    period = agent.params.learning_period
    world_s = agent_s = learning_s = 0.0
    memory: dict[str, float] = {}
    trajectory: list[dict] = []
    started = time.perf_counter()
    for t in range(1, steps + 1):
        a = time.perf_counter()
        motors = agent.step(reading)
        b = time.perf_counter()
        if t == reveal_at and hidden:
            world.reveal(hidden)
        reading = world.step(motors)
        if t == reveal_at and hidden:
            agent.reveal(world.variables)
        c = time.perf_counter()
        world_s += c - b
        if t % period == 0:
            learning_s += b - a
        else:
            agent_s += b - a
        if t in checkpoints:
            memory[f"rss_mib_at_{t}"] = round(resident_megabytes(), 1)
        if memory_every and t % memory_every == 0:
            trajectory.append(_development(agent, t))
    total = time.perf_counter() - started
    memory[f"rss_mib_at_{steps}"] = round(resident_megabytes(), 1)
    snapshot = agent.snapshot()
    world.close()
    return {
        "steps": steps,
        "seed": seed,
        "seconds": round(total, 2),
        "steps_per_second": round(steps / total, 1),
        "world_seconds": round(world_s, 2),
        "agent_step_seconds": round(agent_s, 2),
        "agent_learning_seconds": round(learning_s, 2),
        **memory,
        "peak_rss_mib": round(peak_megabytes(), 1),
        "dbns": snapshot["dbns"],
        "plans": snapshot["plans"],
        "actions": snapshot["actions"],
        **({"trajectory": trajectory} if memory_every else {}),
    }


def _development(agent, t: int) -> dict:
    """Resident memory and the agent's size at step ``t``."""
    snapshot = agent.snapshot()
    return {
        "step": t,
        "rss_mib": round(resident_megabytes(), 1),
        "dbns": snapshot["dbns"],
        "plans": snapshot["plans"],
        "landmarks": sum(snapshot["landmark_counts"].values()),
    }


def profile(steps: int, seed: int, top: int = 25, params=None) -> None:
    """``steps`` steps under cProfile; print the most expensive functions by own time."""
    profiler = cProfile.Profile()
    profiler.enable()
    measure(steps, seed, checkpoints=(), params=params)
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(top)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=150_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--profile", type=int, default=0, metavar="N")
    parser.add_argument("--memory-every", type=int, default=0, metavar="N")
    parser.add_argument("--hidden", default="", help="comma-separated hidden variables")
    parser.add_argument("--reveal-at", type=int, default=None, metavar="T")
    add_set_argument(parser)
    args = parser.parse_args(argv)
    try:
        params = parse_overrides(args.overrides)
    except CommandError as error:
        parser.error(str(error))
    if args.profile:
        profile(args.profile, args.seed, params=params)
        return 0
    if args.memory_every < 0:
        parser.error("--memory-every must be 0 (off) or a positive number of steps")
    hidden = tuple(name for name in args.hidden.split(",") if name)
    from sim.variables import UnknownVariableError, check_sensor_names

    try:
        check_sensor_names(hidden)
    except UnknownVariableError as error:
        parser.error(str(error))
    if args.reveal_at is not None and args.reveal_at < 0:
        parser.error(f"--reveal-at must be at least 0, not {args.reveal_at}")
    result = measure(
        args.steps,
        args.seed,
        params=params,
        memory_every=args.memory_every,
        hidden=hidden,
        reveal_at=args.reveal_at,
    )
    result["hidden"] = list(hidden)
    result["overrides"] = args.overrides
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            if key != "trajectory":
                print(f"{key:24s} {value}")
        for row in result.get("trajectory", []):
            print("  ".join(f"{key} {value}" for key, value in row.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
