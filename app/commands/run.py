"""Run one agent headless in the table-top world, with evaluations and checkpoints.

Prints a progress bar (steps/s, DBNs, closed actions) on stderr and a summary at the end
(``--json`` for machine-readable output).  Examples:

    qlap run --steps 150000 --seed 0 --evaluate-every 10000
    qlap run --steps 300000 --hidden bang,z_f --reveal-at 150000 --checkpoint-dir runs/t0
    qlap run --steps 150000 --seed 3 --set rest_ends_wait=false --set action_choice=iac
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from app.cli import (
    CommandError,
    add_episode_end_argument,
    add_set_argument,
    load_settings,
    parse_overrides,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=150_000, help="agent steps (150000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of world and agent (0)")
    parser.add_argument(
        "--hidden", default="", help="comma-separated hidden variables, e.g. bang,z_f"
    )
    parser.add_argument(
        "--reveal-at", type=int, default=None, help="step after which to reveal them"
    )
    parser.add_argument(
        "--evaluate-every",
        type=int,
        default=10_000,
        help="steps between evaluations; 0 for none (10000)",
    )
    parser.add_argument("--episodes", type=int, default=100, help="episodes per evaluation (100)")
    add_episode_end_argument(parser)
    add_set_argument(parser)
    from qlap.params import choices

    parser.add_argument(
        "--action-choice",
        choices=choices("action_choice"),
        default=None,
        help="how exploration actions are chosen (random, the paper's, or iac): a shorthand "
        "for --set action_choice=...",
    )
    parser.add_argument(
        "--checkpoint-dir",
        type=Path,
        default=None,
        help="folder for checkpoints (none written without it)",
    )
    parser.add_argument("--checkpoint-every", type=int, default=10_000)
    parser.add_argument("--resume", action="store_true", help="continue from the latest checkpoint")
    parser.add_argument("--progress-every", type=int, default=1000)
    parser.add_argument(
        "--snapshots",
        type=Path,
        default=None,
        help="write every progress snapshot as a JSON line to this file",
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _params(args: argparse.Namespace):
    """``--set`` overrides with ``--action-choice`` folded in (one home: ``Params``)."""
    params = parse_overrides(args.overrides)
    if args.action_choice is None:
        return params
    if any(item.split("=", 1)[0].strip() == "action_choice" for item in args.overrides):
        if params.action_choice != args.action_choice:
            raise CommandError(
                f"--action-choice {args.action_choice} but --set action_choice="
                f"{params.action_choice}: give one of them"
            )
    return dataclasses.replace(params, action_choice=args.action_choice)


def _config(args: argparse.Namespace):
    from app.runs.loop import RunConfig, RunConfigError
    from app.runs.memory import check_budget

    hidden = tuple(h.strip() for h in args.hidden.split(",") if h.strip())
    config = RunConfig(
        seed=args.seed,
        steps=args.steps,
        hidden=hidden,
        reveal_at=args.reveal_at,
        evaluate_every=args.evaluate_every or None,
        evaluation_episodes=args.episodes,
        checkpoint_every=args.checkpoint_every or None,
        episode_end=args.episode_end,
        params=_params(args),
    )
    try:
        config.validate()
        check_budget(config, load_settings(None).memory_budget)  # QLAP_RUN_MEMORY, as the API
    except RunConfigError as error:
        raise CommandError(str(error)) from error
    if args.resume and args.checkpoint_dir is None:
        raise CommandError("--resume needs --checkpoint-dir")
    return config


class ProgressBar:
    """A tqdm bar on stderr in steps (rate, ETA), with the DBNs, plans and closed and open
    actions of the latest snapshot; none when stderr is no terminal (a log file, a pipe)."""

    def __init__(self, steps: int, start: int = 0) -> None:
        from tqdm import tqdm

        self.bar = tqdm(
            total=steps,
            initial=start,
            unit="step",
            unit_scale=True,
            file=sys.stderr,
            disable=not sys.stderr.isatty(),
            dynamic_ncols=True,
        )

    def update(self, snapshot: dict) -> None:
        actions = snapshot["actions"]
        self.bar.set_postfix_str(
            f"DBNs {snapshot['dbns']} plans {snapshot['plans']} "
            f"closed {actions['closed']} open {actions['open']}",
            refresh=False,
        )
        self.bar.update(snapshot["step"] - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def _summary(loop, snapshot: dict, seconds: float) -> dict:
    from app.runs.loop import short_evaluation

    structure = loop.agent.structure()
    return {
        "step": loop.t,
        "seconds": round(seconds, 1),
        "steps_per_second_overall": round(loop.t / seconds, 1) if seconds > 0 else None,
        "evaluation_seconds": round(loop.evaluation_seconds, 1),
        "dbns": snapshot["dbns"],
        "plans": snapshot["plans"],
        "actions": snapshot["actions"],
        "bang_action": snapshot["bang_action"],
        "blocks_replaced": snapshot["blocks_replaced"],
        "falls": snapshot["replacement_reasons"].get("fell", 0),
        "block_moved_steps": snapshot["block_moved_steps"],
        "landmarks": snapshot["landmarks"],
        "non_motor_actions": [
            {k: a[k] for k in ("name", "status", "rate", "attempts", "plans", "calls")}
            for a in structure["actions"]
            if not a["motor"]
        ],
        "evaluations": [
            {
                **short_evaluation(e),
                # episodes in which qa(bang, 1) was called, and those of them that succeeded
                # (None in evaluations of old logs)
                "called_episodes": e.get("called_episodes"),
                "called_successes": e.get("called_successes"),
                # mean (and standard error) of own minus babbling reward, episode by episode
                "paired_difference": e.get("paired_difference"),
                "paired_stderr": e.get("paired_stderr"),
            }
            for e in loop.evaluations
        ],
    }


def _print_summary(summary: dict) -> None:
    print(
        f"steps {summary['step']} in {summary['seconds']} s "
        f"({summary['steps_per_second_overall']} steps/s overall, "
        f"{summary['evaluation_seconds']} s evaluating)"
    )
    print(
        f"DBNs {summary['dbns']}, plans {summary['plans']}, actions {summary['actions']}, "
        f"blocks replaced {summary['blocks_replaced']} (falls {summary['falls']}), "
        f"block moved on {summary['block_moved_steps']} steps"
    )
    for action in summary["non_motor_actions"]:
        calls = action["calls"]
        print(
            f"  {action['name']:32s} {action['status']:6s} rate {action['rate']:.2f} "
            f"attempts {action['attempts']:5d} plans {len(action['plans'])} "
            f"calls expl {calls.get('exploration', 0)} sub {calls.get('subaction', 0)}"
        )
    for e in summary["evaluations"]:
        called = ""
        if e["has_task_action"] and e.get("called_episodes") is not None:
            called = (
                f"; qa(bang, 1) called in {e['called_episodes']} episodes, "
                f"{e['called_successes']} of them successes"
            )
        if e["has_task_action"] and e.get("paired_difference") is not None:
            called += (
                f"; paired difference {e['paired_difference']:+.3f} ± {e['paired_stderr']:.3f}"
            )
        print(
            f"  eval @{e['step']:7d}: {e['mean_reward']:+.3f} ± {e['stderr']:.3f} "
            f"(success {e['success_rate']:.2f}; babbling {e['baseline_mean_reward']:+.3f} ± "
            f"{e['baseline_stderr']:.3f}){'' if e['has_task_action'] else ' [no qa(bang, 1)]'}"
            f"{called}"
        )


def run(args: argparse.Namespace) -> int:
    from app.runs.loop import RunLoop

    config = _config(args)
    started = time.perf_counter()
    snapshots = open(args.snapshots, "w", encoding="utf-8") if args.snapshots else None
    last: dict = {}
    bar: ProgressBar | None = None

    def on_progress(snapshot: dict) -> None:
        last.clear()
        last.update(snapshot)
        if snapshots is not None:
            snapshots.write(json.dumps(snapshot, allow_nan=False) + "\n")
        if bar is not None:
            bar.update(snapshot)

    try:
        loop = RunLoop(config, checkpoint_dir=args.checkpoint_dir, resume=args.resume)
    except ValueError as error:  # unknown hidden variable, unreadable checkpoint, ...
        raise CommandError(str(error)) from error
    with loop:
        bar = None if args.quiet else ProgressBar(config.steps, loop.t)
        try:
            loop.run(on_progress=on_progress, progress_every=max(1, args.progress_every))
        finally:
            if bar is not None:
                bar.close()
        if loop.checkpoint_dir is not None and config.checkpoint_every:
            loop.checkpoint()
        final = loop.snapshot() if not last or last["step"] != loop.t else last
        summary = _summary(loop, final, time.perf_counter() - started)
    if snapshots is not None:
        snapshots.close()
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        _print_summary(summary)
    return 0
