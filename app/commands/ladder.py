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
    parser.add_argument(
        "--save",
        type=Path,
        default=None,
        metavar="DIR",
        help="keep each fresh agent as DIR/seed<S>/step-<T> (ladder it again later)",
    )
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
        save = None if args.save is None else str(args.save)
        jobs = [(seed, args.steps, params, args.probe, save) for seed in seeds]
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
                {"agents": results, "summary": summary(results), "pushes": push_rows(results)},
                indent=2,
                ensure_ascii=False,
            )
        )
        return 0
    for result in results:
        print_ladder(result)
    if len(results) > 1:
        print_summary(summary(results))
        print_pushes(results)
    return 0


def _fresh(seed: int, steps: int, params, probe: int, save: str | None = None) -> dict:
    """Run a fresh agent (the world and agent of ``qlap run --seed``) and ladder it; with
    ``save``, keep it as ``save/seed<S>/step-<T>``."""
    from app.runs.loop import RunConfig, RunLoop

    loop = RunLoop(
        RunConfig(seed=seed, steps=steps, params=params, evaluate_every=0, checkpoint_every=0)
    )
    for _ in range(steps):
        loop.step()
    if save is not None:
        loop.agent.save(Path(save) / f"seed{seed}" / f"step-{loop.agent.t}")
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
    pushes = [i for i, link in enumerate(results[0]["links"]) if "block moves" in link["name"]]
    pushes = [i for i in pushes if "contact" in results[0]["links"][i]["name"]]
    rows.append(
        {
            "name": "the push in at least two directions",
            "holds": sum(sum(r["links"][i]["holds"] for i in pushes) >= 2 for r in results),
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
        text = "world: true levels " + ", ".join(
            f"{k} {', '.join(str(v) for v in values)}" for k, values in levels
        )
        for mark, row in world.get("crossings", {}).items():
            text += (
                f"\n           {mark}: {row['crossings']} lined-up crossings toward contact, "
                f"the block started later in {row['followed_later']}, in the same step in "
                f"{row['same_step']}, not at all in {row['not_followed']}"
            )
        return text
    p = "-" if world["probability"] is None else f"{world['probability']:.2f}"
    text = (
        f"world: {world['followed']} of {world['causes']} ({p}): {world['cause']} ⇒ "
        f"{world['effect']}"
    )
    if "approaches_own" in world:
        text += (
            f"\n           lined-up approaches: {world['approaches_babbled']} on babbled steps "
            f"({world['approaches_babbled_per_40k']} per 40 000), {world['approaches_own']} on "
            f"its own ({world['approaches_own_per_40k']} per 40 000)"
        )
    return text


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
    text = (
        f"agent: {found['text']} brel {found['brel']:.2f} over {found['trials']} trials, "
        f"made at {found['created_at']}, {plan_text}"
    )
    lined = found.get("lined_up")
    if lined:
        text += (
            f"; of its last {lined['buffered']} trials {lined['lined_up']} lined up, "
            f"{lined['lined_up_successes']} of them succeeded"
        )
    return text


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


def push_rows(results: list[dict]) -> list[dict]:
    """Per agent: each push direction's best hand–block DBN (brel, lined-up trials, plan
    record) and lined-up approaches on its own steps per 40 000; the reach-limit share."""
    rows = []
    for result in results:
        row: dict = {"source": result["source"]}
        for link in result["links"]:
            if not link["name"].startswith("contact ⇒"):
                continue
            direction = link["name"].split("block moves ")[1].split(" ")[0]
            dbn, world = link["agent"], link["world"] or {}
            plan = dbn["plan"] if dbn else None
            row[direction] = {
                "brel": None if dbn is None else dbn["brel"],
                "plan": None if plan is None else f"{plan['successes']}/{plan['attempts']}",
                "lined_up": None if dbn is None else dbn.get("lined_up"),
                "own_per_40k": world.get("approaches_own_per_40k"),
                "holds": link["holds"],
            }
        seen = result.get("experience") or {}
        row["reach_limit_own"] = seen.get("hand_at_reach_limit_own")
        rows.append(row)
    return rows


def print_pushes(results: list[dict]) -> None:
    print("the push, per agent (brel of the best hand–block DBN, its plan's record, lined-up")
    print("approaches on its own steps per 40 000; the hand at a reach limit on its own steps):")
    for row in push_rows(results):
        cells = []
        for direction in ("right", "left", "far"):
            cell = row.get(direction)
            if cell is None:
                continue
            brel = "-" if cell["brel"] is None else f"{cell['brel']:.2f}"
            mark = " ✓" if cell["holds"] else ""
            cells.append(
                f"{direction} {brel} plan {cell['plan'] or '-'} own {cell['own_per_40k']}{mark}"
            )
        print(f"  {row['source']}: " + "; ".join(cells) + f"; limit {row['reach_limit_own']}")
