"""Drive the table-top world headless with random motors and print its variables.

The motors babble (a random command held 5 to 20 steps, §8).  A compact table of
every visible variable is printed every K steps, then a summary of the blocks replaced.
Example:  qlap world --steps 400 --every 40 --hidden bang,z_f
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from app.cli import CommandError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=200, help="world steps to run (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of world and motors (default 0)")
    parser.add_argument(
        "--hidden", default="", help="comma-separated variables to hide, e.g. bang,z_f"
    )
    parser.add_argument("--every", type=int, default=20, help="print every K steps (default 20)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")


def _hidden_names(text: str) -> tuple[str, ...]:
    from sim.variables import SENSOR_NAMES

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    for name in names:
        if name not in SENSOR_NAMES:
            raise CommandError(
                f"unknown variable {name!r} in --hidden; valid: {', '.join(SENSOR_NAMES)}"
            )
    return names


def _check(args: argparse.Namespace) -> tuple[str, ...]:
    if args.steps < 1:
        raise CommandError(f"--steps must be at least 1, got {args.steps}")
    if args.every < 1:
        raise CommandError(f"--every must be at least 1, got {args.every}")
    return _hidden_names(args.hidden)


def drive(steps: int, seed: int, hidden: tuple[str, ...], every: int) -> dict[str, Any]:
    """Run the world and collect readings every ``every`` steps plus the final counters."""
    import numpy as np

    from sim.random_motors import random_motors
    from sim.world import World

    rng = np.random.default_rng(seed)
    with World(seed=seed, hidden=hidden) as world:
        rows = [{"step": 0, **world.reset()}]
        motors = random_motors(rng)
        start = time.perf_counter()
        for step in range(1, steps + 1):
            reading = world.step(next(motors))
            if step % every == 0 or step == steps:
                rows.append({"step": step, **reading})
        seconds = time.perf_counter() - start
        return {
            "variables": [
                {"name": v.name, "kind": v.kind, "low": v.low, "high": v.high}
                for v in world.variables
            ],
            "readings": rows,
            "steps": steps,
            "blocks_replaced": world.blocks_replaced,
            "replacement_reasons": dict(world.replacement_reasons),
            "block_length": world.block_length,
            "steps_per_second": steps / seconds,
        }


def _table(result: dict[str, Any]) -> str:
    names = ["step"] + [v["name"] for v in result["variables"]]
    lines = ["".join(f"{name:>8}" for name in names)]
    for row in result["readings"]:
        cells = [f"{row['step']:>8d}"] + [f"{row[name]:>8.3f}" for name in names[1:]]
        lines.append("".join(cells))
    reasons = ", ".join(f"{k} {v}" for k, v in result["replacement_reasons"].items())
    lines.append(
        f"{result['steps']} steps, {result['blocks_replaced']} blocks replaced ({reasons}), "
        f"block length now {result['block_length']:.3f}, {result['steps_per_second']:.0f} steps/s"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    hidden = _check(args)
    result = drive(args.steps, args.seed, hidden, args.every)
    print(json.dumps(result) if args.json else _table(result))
    return 0
