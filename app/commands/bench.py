"""Benchmark a part of the project: qlap bench TARGET (targets: see below).

Runs in this one process and prints the rate; --json prints one JSON object.
Example:  qlap bench world --steps 20000
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

from app.cli import CommandError


def _bench_world(steps: int | None, seed: int) -> dict[str, Any]:
    """World steps per second with random motors (issue 2, "Speed")."""
    from sim.benchmark import measure_world

    return measure_world(steps=steps or 20_000, seed=seed).as_dict()


def _describe_world(result: dict[str, Any]) -> str:
    return (
        f"world: {result['steps_per_second']:.0f} steps/s over {result['steps']} steps "
        f"({result['substeps']} substeps/step; bare physics of the same commands "
        f"{result['physics_steps_per_second']:.0f} steps/s; the world's own cost "
        f"{result['python_microseconds_per_step']:.1f} µs/step; "
        f"{result['blocks_replaced']} blocks replaced)"
    )


TARGETS: dict[str, tuple[Callable[[int | None, int], dict[str, Any]], Callable[[dict], str]]] = {
    "world": (_bench_world, _describe_world),
}
"""Target name -> (measure(steps, seed) -> result dict, describe(result) -> one line)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", help=f"what to benchmark: {', '.join(TARGETS)}")
    parser.add_argument("--steps", type=int, default=None, help="steps to time (target's default)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    if args.target not in TARGETS:
        raise CommandError(f"unknown target {args.target!r}; valid: {', '.join(TARGETS)}")
    if args.steps is not None and args.steps < 1:
        raise CommandError(f"--steps must be at least 1, got {args.steps}")
    measure, describe = TARGETS[args.target]
    result = measure(args.steps, args.seed)
    print(json.dumps({"target": args.target, **result}) if args.json else describe(result))
    return 0
