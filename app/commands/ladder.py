"""The chain to qa(bang, 1) link by link: the world's ground truth beside what the agent learned.

For each saved agent (a ``step-<t>`` checkpoint or a folder of them), or for fresh agents run
here for ``--seeds`` (``--steps`` each, no evaluation), prints each link — motor ⇒ hand; hand ⇒
contact landmarks (x_rl, x_lr, both ends of y_tb); contact ⇒ the block moves (right, left,
far); the block moves ⇒ it crosses an edge; ⇒ it falls (z_f'→−); ⇒ bang — with, beside it, the
same link measured on the raw readings of the agent's own history (the world's truth: how often
the cause happened, how often the effect followed), the agent's most reliable DBN for it (its
context, brel, trials, step made, plan and the plan's record) and the action on its effect.
``--probe N`` also runs qa(bang, 1) for N episodes against a babbling copy in the same
episodes.  With several agents, a last table counts in how many each link holds.

    qlap ladder runs/t0
    qlap ladder --seeds 0,1,2,3,4 --steps 150000 --probe 50
    qlap ladder runs/t0 runs/t1 --json
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from app.cli import CommandError, add_set_argument, load_agent_checkpoint, parse_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "checkpoints",
        type=Path,
        nargs="*",
        help="agent checkpoints, or folders of them (the latest each)",
    )
    parser.add_argument(
        "--seeds", default=None, help="comma-separated seeds: run a fresh agent for each instead"
    )
    parser.add_argument(
        "--steps", type=int, default=150_000, help="steps of each fresh agent (150000)"
    )
    add_set_argument(parser)
    parser.add_argument(
        "--probe",
        type=int,
        default=0,
        metavar="EPISODES",
        help="also run qa(bang, 1) for this many episodes against babbling (0)",
    )
    parser.add_argument("--workers", type=int, default=2, help="fresh agents run at once (2)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    if bool(args.checkpoints) == bool(args.seeds):
        raise CommandError("give checkpoints or --seeds (one of the two)")
    if args.steps < 1:
        raise CommandError(f"--steps must be at least 1, not {args.steps}")
    if args.probe < 0:
        raise CommandError(f"--probe must be 0 or more, not {args.probe}")
    if args.workers < 1:
        raise CommandError(f"--workers must be at least 1, not {args.workers}")
    if args.seeds:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise CommandError(
                f"--seeds takes comma-separated integers, not {args.seeds!r}"
            ) from None
        params = parse_overrides(args.overrides)
        jobs = [(seed, args.steps, params, args.probe) for seed in seeds]
        if args.workers == 1 or len(jobs) == 1:
            results = [_fresh(*job) for job in jobs]
        else:
            with ProcessPoolExecutor(min(args.workers, len(jobs))) as pool:
                results = list(pool.map(_fresh, *zip(*jobs, strict=True)))
    else:
        if args.overrides:
            raise CommandError("--set applies to fresh agents (--seeds) only")
        results = []
        for path in args.checkpoints:
            agent, found = load_agent_checkpoint(path)
            results.append({"source": str(found), **_of(agent, args.probe, agent.t)})
    if args.json:
        print(
            json.dumps(
                {"agents": results, "summary": summary(results)}, indent=2, ensure_ascii=False
            )
        )
        return 0
    for result in results:
        print_ladder(result)
    if len(results) > 1:
        print_summary(summary(results))
    return 0


def _fresh(seed: int, steps: int, params, probe: int) -> dict:
    """Run a fresh agent (the world and agent of ``qlap run --seed``) and ladder it."""
    from app.runs.loop import RunConfig, RunLoop

    loop = RunLoop(
        RunConfig(seed=seed, steps=steps, params=params, evaluate_every=0, checkpoint_every=0)
    )
    for _ in range(steps):
        loop.step()
    return {"source": f"seed {seed}, {steps} steps", **_of(loop.agent, probe, seed)}


def _of(agent, probe: int, seed: int) -> dict:
    from app.diagnostics.ladder import ladder, probe_bang
    from sim.world import World

    found = None
    if probe:
        with World(seed=seed) as world:
            found = probe_bang(agent, world, probe, seed)
    return ladder(agent, found)


def summary(results: list[dict]) -> list[dict]:
    """Per link, in how many agents it holds."""
    if not results:
        return []
    rows = []
    for i, link in enumerate(results[0]["links"]):
        rows.append(
            {
                "name": link["name"],
                "holds": sum(r["links"][i]["holds"] for r in results),
                "agents": len(results),
            }
        )
    rows.append(
        {
            "name": "qa(bang, 1) exists",
            "holds": sum(r["task"]["exists"] for r in results),
            "agents": len(results),
        }
    )
    return rows


def _world_text(world: dict | None) -> str:
    if not world:
        return "world: -"
    if "true_levels" in world:
        levels = world["true_levels"].items()
        return "world: true levels " + ", ".join(
            f"{k} {', '.join(str(v) for v in values)}" for k, values in levels
        )
    p = "-" if world["probability"] is None else f"{world['probability']:.2f}"
    return (
        f"world: {world['followed']} of {world['causes']} ({p}): {world['cause']} ⇒ "
        f"{world['effect']}"
    )


def _agent_text(link: dict) -> str:
    found = link["agent"]
    if found is None:
        return "agent: no DBN"
    if "text" not in found:  # the landmark link
        parts = []
        for name, row in found.items():
            levels = ", ".join(
                f"{level['true']}: {'-' if level['nearest'] is None else level['nearest']}"
                f"{' ✓' if level['found'] else ''}"
                for level in row["levels"]
            )
            parts.append(f"{name} [{levels}] of {len(row['landmarks'])} landmarks")
        text = "agent: nearest landmark to each true level: " + "; ".join(parts)
        for value, skill in link.get("skills", {}).items():
            dbn, action = skill["dbn"], skill["action"]
            text += (
                f"\n           into {value}: "
                + (f"{dbn['text']} brel {dbn['brel']:.2f}" if dbn else "no DBN")
                + "; "
                + (
                    f"action {action['status']}, rate {action['rate']:.2f}"
                    if action
                    else "no action"
                )
            )
        return text
    plan = found["plan"]
    plan_text = (
        "no plan"
        if plan is None
        else (f"a plan, {plan['successes']} of {plan['attempts']} succeeded")
    )
    return (
        f"agent: {found['text']} brel {found['brel']:.2f} over {found['trials']} trials, "
        f"made at {found['created_at']}, {plan_text}"
    )


def print_ladder(result: dict) -> None:
    print(
        f"ladder of {result['source']} (step {result['step']}: {result['dbns']} DBNs, "
        f"{result['plans']} plans, {result['landmarks']} landmarks; the world's side over the "
        f"last {result['history_steps']} steps)"
    )
    seen = result.get("experience")
    if seen:
        print(
            f"  the block moved on the table on {seen['block_moved_per_10k_babbled']} of "
            f"10 000 babbled steps ({seen['babbled_steps']} held), "
            f"{seen['block_moved_per_10k_own']} of 10 000 of its own ({seen['own_steps']}); "
            f"the hand at a reach limit on {seen['hand_at_reach_limit_babbled']} and "
            f"{seen['hand_at_reach_limit_own']} of them"
        )
    for link in result["links"]:
        mark = "holds" if link["holds"] else "BROKEN"
        print(f"  [{mark:6}] {link['name']}")
        print(f"           {_world_text(link['world'])}")
        print(f"           {_agent_text(link)}")
        action = link.get("action")
        if action:
            print(
                f"           action {action['name']}: {action['status']}, rate "
                f"{action['rate']:.2f} over {action['attempts']} attempts, "
                f"{action['plans']} plans"
            )
    task = result["task"]
    if not task["exists"]:
        print("  qa(bang, 1): none")
    else:
        print(
            f"  qa(bang, 1): {task['status']}, rate {task['rate']:.2f}; plans: "
            + ("; ".join(task["plans"]) or "none")
        )
    probe = task.get("probe")
    if probe:
        print(
            f"  probe: reached {probe['reached']} of {probe['episodes']} (babbling "
            f"{probe['baseline_reached']}), reward {probe['reward']:+.2f} against "
            f"{probe['baseline_reward']:+.2f}, paired difference "
            f"{probe['paired_difference']:+.2f}"
        )
    print()


def print_summary(rows: list[dict]) -> None:
    print("links that hold, by agent count:")
    for row in rows:
        print(f"  {row['holds']:3d} of {row['agents']}  {row['name']}")
