"""How an agent spends its own steps: its call stack's top frame, its goals, its hand's place.

Runs fresh agents (the world and agent of ``qlap run --seed``) and, over their own steps (not
babbled) after ``--since``, prints the share each top frame takes (choosing, running a
subaction, waiting for its goal; with the hand pressed against a reach limit or not), the goal
variables, whether the waits for a magnitude goal make progress, and how often the block moved.

    qlap practice --seeds 0,1 --steps 100000
    qlap practice --seeds 0,1,2,3,4 --set rest_ends_wait=false --json
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

from app.cli import CommandError, add_set_argument, parse_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (0)")
    parser.add_argument("--steps", type=int, default=100_000, help="steps of each agent (100000)")
    parser.add_argument(
        "--since", type=int, default=40_000, help="count the steps after this one (40000)"
    )
    add_set_argument(parser)
    parser.add_argument("--workers", type=int, default=2, help="agents run at once (2)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    from app.diagnostics.practice import practice

    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise CommandError(f"--seeds must be integers with commas, not {args.seeds!r}") from None
    if not seeds:
        raise CommandError("--seeds names no seed")
    if args.steps < 1 or args.since < 0 or args.since >= args.steps:
        raise CommandError("--steps must be at least 1 and --since between 0 and --steps")
    if args.workers < 1:
        raise CommandError("--workers must be at least 1")
    params = parse_overrides(args.overrides)
    jobs = [(seed, args.steps, args.since, params) for seed in seeds]
    if args.workers == 1 or len(jobs) == 1:
        results = [practice(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=min(args.workers, len(jobs))) as pool:
            results = list(pool.map(practice, *zip(*jobs, strict=True)))
    if args.json:
        print(json.dumps(results, indent=1))
        return 0
    for result in results:
        print(
            f"seed {result['seed']}: {result['own_steps']} own steps after {result['since']}; "
            f"hand at a reach limit {result['hand_at_limit']:.0%}; block moved "
            f"{result['block_moved_per_10k_own_steps']} per 10 000"
        )
        for title, key in (
            ("top frame", "top_frame"),
            ("goal variable", "goal_variables"),
            ("waits for a magnitude goal", "magnitude_waits"),
        ):
            shares = ", ".join(f"{name} {share:.0%}" for name, share in result[key].items())
            print(f"  {title}: {shares}")
    return 0
