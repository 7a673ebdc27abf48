"""Probe a saved agent's skill: a frozen copy calls one of its actions again and again.

Loads an agent checkpoint (``qlap run --checkpoint-dir`` and the studies write them; give the
checkpoint, e.g. ``runs/t0/step-150000``, or its folder for the latest one) and, in N episodes of
at most M steps from random placements of block and hand (as the evaluation, §9, does
with ``qa(bang, 1)``), lets a frozen copy call the action over and over; then a babbling copy of
the same agent in the same episodes.  Prints, for both, in how many episodes the action's goal
event happened (and after how many steps), how often the block moved and fell, and the
action's plans with their record so far.  Examples:

    qlap probe runs/t0 --action "qa(e_r', (-∞, 0))"
    qlap probe runs/t0/step-150000 --action "qa(x_rl, (-0.2, 1.8))" --episodes 100 --json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli import CommandError, load_agent_checkpoint

"""Change of a block edge's distance (e_l, e_r, e_t) in one step that counts as the block moving."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", type=Path, help="an agent checkpoint, or a folder of them")
    parser.add_argument(
        "--action",
        default="qa(bang, 1)",
        help="the action to call, as the dashboard names it (qa(bang, 1))",
    )
    parser.add_argument("--episodes", type=int, default=40, help="episodes (40)")
    parser.add_argument("--steps", type=int, default=300, help="steps per episode (300)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes (0)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def watch(before, after) -> list[str]:
    """What one world step showed: the block moved, the block fell (reached the floor)."""
    from sim.variables import BLOCK_MOVED, BLOCK_READINGS

    seen = []
    if any(abs(after[k] - before[k]) > BLOCK_MOVED for k in BLOCK_READINGS if k in after):
        seen.append("block moved")
    if after.get("bang", 0.0) >= 0.5:
        seen.append("block fell")
    return seen


def _check(args: argparse.Namespace) -> None:
    if args.episodes < 1:
        raise CommandError(f"--episodes must be at least 1, not {args.episodes}")
    if args.steps < 1:
        raise CommandError(f"--steps must be at least 1, not {args.steps}")


def _plans(agent, action) -> list[dict]:
    rows = []
    for plan_id in action.plans:
        plan, dbn = agent.plans[plan_id], agent.model.dbns[plan_id]
        rows.append(
            {
                "dbn": str(dbn),
                "brel": round(dbn.brel, 3),
                "successes": plan.successes,
                "attempts": plan.attempts,
            }
        )
    return rows


def _line(label: str, steps, labels, episodes: int) -> str:
    reached = [s for s in steps if s is not None]
    mean = f", after {sum(reached) / len(reached):.0f} steps on average" if reached else ""
    moved = sum("block moved" in e for e in labels)
    fell = sum("block fell" in e for e in labels)
    return (
        f"{label}: goal in {len(reached)}/{episodes} episodes{mean}; "
        f"block moved in {moved}, fell in {fell}"
    )


def run(args: argparse.Namespace) -> int:
    _check(args)
    agent, path = load_agent_checkpoint(args.checkpoint)
    action = agent.action(args.action)
    if action is None:
        names = sorted(a.name for a in agent.actions.values() if not a.motor)
        variable = args.action.removeprefix("qa(").partition(",")[0].strip()
        same = [n for n in names if n.startswith(f"qa({variable},")]
        listed = f"its actions on {variable}: " if same else "its actions: "
        raise CommandError(
            f"the agent at step {agent.t} has no action {args.action!r}; {listed}"
            + (", ".join(same or names) or "none but the motors")
        )
    if action.motor:
        raise CommandError(
            f"{action.name} is a motor action: it sets its value at once, there is no plan to probe"
        )
    from qlap.evaluation import probe
    from sim.world import World

    with World(seed=args.seed) as world:
        result = probe(agent, world, action.name, args.episodes, args.steps, args.seed, watch)
    plans = _plans(agent, action)
    if args.json:
        data = {
            "checkpoint": str(path),
            "step": agent.t,
            "status": action.status(agent.params),
            "success_rate": action.success_rate,
            "plans": plans,
            **result.to_dict(),
        }
        print(json.dumps(data, indent=2))
        return 0
    print(
        f"{action.name} of the agent at step {agent.t} ({path}): "
        f"{action.status(agent.params)}, success rate {action.success_rate:.2f} "
        f"over {action.attempts} attempts"
    )
    for row in plans:
        print(f"  plan {row['dbn']}  brel {row['brel']:.2f}  {row['successes']}/{row['attempts']}")
    calls = sum(result.calls)
    print(
        _line("calling it", result.goal_steps, result.labels, result.episodes)
        + f"; called {calls} times, in {sum(c > 0 for c in result.calls)} episodes"
    )
    print(_line("babbling  ", result.baseline_goal_steps, result.baseline_labels, result.episodes))
    return 0
