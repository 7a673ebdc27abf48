"""Benchmark a part of the project: qlap bench TARGET [options] (qlap bench TARGET --help).

Targets:
  world        world steps per second with random motors (--steps, --seed, --json)
  loop         the whole loop, world + agent: steps/s, memory, where the time goes
  model        QLAP's model layer alone on a recorded babbling trace
  trace        record that babbling trace
  dashboard    the dashboard in Chromium: cold load, 3D playback, follow live; metrics latency
  scene        what recording the scene every step costs a run (steps/s, bytes per 150 000 steps)
  study        a study's agents per minute: 1 and 2 workers, a 2-node Ray cluster
  fingerprint  one line of behaviour (DBNs, plans, motor-command hash) for refactor checks
Example:  qlap bench loop --steps 150000 --seed 0
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

from app.cli import CommandError


def _bench_world(steps: int | None, seed: int) -> dict[str, Any]:
    """World steps per second with random motors."""
    from app.bench.world import measure_world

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


SCRIPTS = {
    "loop": "app.bench.loop",
    "model": "app.bench.model",
    "trace": "app.bench.record_trace",
    "dashboard": "app.bench.dashboard",
    "scene": "app.bench.scene",
    "fingerprint": "app.bench.fingerprint",
    "study": "app.bench.study",
}
"""Targets with options of their own: the module whose ``main(argv)`` runs them."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", help=f"what to benchmark: {', '.join([*TARGETS, *SCRIPTS])}")
    parser.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def _target_parser(target: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"qlap bench {target}", exit_on_error=False)
    parser.add_argument("--steps", type=int, default=None, help="steps to time (target's default)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def run(args: argparse.Namespace) -> int:
    if args.target in SCRIPTS:
        import importlib

        return importlib.import_module(SCRIPTS[args.target]).main(args.rest)
    if args.target not in TARGETS:
        valid = ", ".join([*TARGETS, *SCRIPTS])
        raise CommandError(f"unknown target {args.target!r}; valid: {valid}")
    try:
        options, unknown = _target_parser(args.target).parse_known_args(args.rest)
    except argparse.ArgumentError as error:
        raise CommandError(str(error)) from None
    if unknown:
        raise CommandError(f"unknown arguments for {args.target}: {' '.join(unknown)}")
    target = args.target
    args = options
    if args.steps is not None and args.steps < 1:
        raise CommandError(f"--steps must be at least 1, got {args.steps}")
    measure, describe = TARGETS[target]
    result = measure(args.steps, args.seed)
    print(json.dumps({"target": target, **result}) if args.json else describe(result))
    return 0
