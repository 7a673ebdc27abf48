"""Why a DBN has not formed: a saved agent's pair statistics, judged by the rules of §3.

Loads an agent checkpoint (a ``step-<t>`` file of ``qlap run --checkpoint-dir``, of a study or
of the dashboard's runs, or their folder for the latest) and lists the pairs ``E1 ⇒ E2`` its
statistics hold for a consequent (or from an antecedent): how often ``E1`` happened, how often
``E2`` followed soon, ``P(soon E2 | E1)`` against ``P(soon E2)``, and which rules keep the pair
from becoming a DBN at the next learning step — too few occurrences, too little lift, an
existing or retired DBN, an event split by a landmark, restriction 1 (then the most reliable
DBN that predicts ``E1``, so the chain can be followed down), or a closed action.  Events are
written as the dashboard writes them, or as the action on them:

    qlap pairs runs/t0 --consequent "bang→1"
    qlap pairs runs/t0/step-150000 --consequent "qa(z_f', (-∞, 0))" --top 40 --json
    qlap pairs runs/t0 --antecedent "e_r'->-"
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli import CommandError, load_agent_checkpoint


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", type=Path, help="an agent checkpoint, or a folder of them")
    parser.add_argument(
        "--consequent",
        default=None,
        help="the pairs' E2, e.g. bang→1 or qa(bang, 1) (at least one of "
        "--consequent and --antecedent)",
    )
    parser.add_argument("--antecedent", default=None, help="the pairs' E1, e.g. e_r'→−")
    parser.add_argument(
        "--top", type=int, default=25, help="pairs listed, most probable first (25)"
    )
    parser.add_argument(
        "--min-successes",
        type=int,
        default=1,
        help="leave out pairs with fewer n(E1 ∧ soon E2) (1)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    from app.diagnostics.pairs import UnknownEventError, report

    if not args.consequent and not args.antecedent:
        raise CommandError("give --consequent or --antecedent (or both)")
    if args.top < 1:
        raise CommandError(f"--top must be at least 1, not {args.top}")
    if args.min_successes < 0:
        raise CommandError(f"--min-successes must be 0 or more, not {args.min_successes}")
    agent, path = load_agent_checkpoint(args.checkpoint)
    try:
        data = report(agent, args.consequent, args.antecedent, args.top, args.min_successes)
    except UnknownEventError as error:
        raise CommandError(f"--{error.role}: {error}") from None
    if args.json:
        print(json.dumps({"checkpoint": str(path), **data}, indent=2, ensure_ascii=False))
        return 0
    rules, rows = data["rules"], data["pairs"]
    print(
        f"pairs of the agent at step {agent.t} ({path}): {data['pairs_found']} found"
        + (f", the {args.top} most probable" if data["pairs_found"] > args.top else "")
    )
    print(
        f"a pair becomes a DBN with n(E1) ≥ {rules['min_antecedent_count']}, n(E1 ∧ soon E2) ≥ "
        f"{rules['min_pair_successes']}, P(soon E2 | E1) ≥ {rules['min_pair_lift']} · "
        f"P(soon E2) and {rules['min_pair_gain']} above it, E1 a motor event or reliably "
        f"predicted (brel > {rules['deterministic_reliability']}), qa(E2) not closed; "
        f"'soon' is {rules['soon_window']} steps"
    )
    for row in rows:
        side = f" ({row['side']})" if row["side"] else ""
        lift = f"{row['lift']:.1f}x" if row["lift"] is not None else "-"
        print(
            f"  {row['antecedent']} ⇒ {row['consequent']}{side}  n(E1) {row['n_antecedent']}"
            f"  n(E1 ∧ soon E2) {row['n_pair']}  P {row['probability']:.2f} against "
            f"{row['base_probability']:.4f} ({lift})"
        )
        print(f"      {row['verdict']}")
    return 0
