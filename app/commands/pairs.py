"""Why a DBN has not formed: a saved agent's pair statistics, judged by QLAP.md §3's rules.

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
    parser.add_argument("--consequent", default=None,
                        help="the pairs' E2, e.g. bang→1 or qa(bang, 1) (at least one of "
                             "--consequent and --antecedent)")
    parser.add_argument("--antecedent", default=None, help="the pairs' E1, e.g. e_r'→−")
    parser.add_argument("--top", type=int, default=25,
                        help="pairs listed, most probable first (25)")
    parser.add_argument("--min-successes", type=int, default=1,
                        help="leave out pairs with fewer n(E1 ∧ soon E2) (1)")
    parser.add_argument("--json", action="store_true", help="print JSON")


def normalise(text: str) -> str:
    """An event's text, compared without spaces and with ASCII spellings allowed."""
    text = "".join(text.split())
    for ascii_form, symbol in (("->", "→"), ("−", "-"), ("inf", "∞")):
        text = text.replace(ascii_form, symbol)
    return text


def find_event(agent, text: str, option: str) -> int:
    """The id of the event ``text`` names (an event or ``qa(...)``) in the agent's table."""
    from qlap.actions import action_name

    wanted = normalise(text)
    table = agent.model.events
    for event_id in range(len(table)):
        event = table[event_id]
        if wanted in (normalise(str(event)), normalise(action_name(event))):
            return event_id
    variable = text.removeprefix("qa(").replace("->", "→").split("→")[0].split(",")[0].strip()
    same = sorted({str(table[i]) for i in range(len(table)) if table[i].variable == variable
                   and agent.model.exists(table[i])})
    known = f"its events on {variable}: {', '.join(same)}" if same else (
        f"it has no variable {variable!r}; its variables: " + ", ".join(agent.model.order))
    raise CommandError(f"{option}: the agent at step {agent.t} has no event {text!r}; {known}")


def judge(agent, consequent: int | None, antecedent: int | None, min_successes: int) -> list[dict]:
    """Every pair in the agent's statistics with that consequent and/or antecedent, with its
    counts and the rules that block it (``Model.pair_blockers``), most probable first."""
    from qlap.model import PAIR_EXISTS, PAIR_RESTRICTION_1
    from qlap.statistics import unsided

    model = agent.model
    predicted = {d.consequent for d in model.dbns.values() if d.sufficiently_deterministic}
    rows = []
    for pair in model.pairs.candidates():
        e2_id = unsided(pair.consequent)
        if consequent is not None and e2_id != consequent:
            continue
        if antecedent is not None and pair.antecedent != antecedent:
            continue
        if pair.successes < min_successes:
            continue
        e1, e2 = model.events[pair.antecedent], model.events[e2_id]
        blockers = model.pair_blockers(pair, e1, e2, predicted, agent.is_closed)
        row = {
            "antecedent": str(e1),
            "consequent": str(e2),
            "side": None if pair.consequent >= 0 else (
                "from above" if (-pair.consequent - 1) % 2 else "from below"),
            "n_antecedent": pair.antecedent_count,
            "n_pair": pair.successes,
            "probability": round(pair.probability, 4),
            "base_probability": round(pair.base_probability, 5),
            "lift": round(pair.probability / pair.base_probability, 2)
            if pair.base_probability > 0 else None,
            "blockers": blockers,
        }
        if PAIR_EXISTS in blockers:
            dbn = model.dbn_for(e1, e2)
            row["dbn"] = {"id": dbn.id, "text": str(dbn), "brel": round(float(dbn.brel), 3),
                          "plan": dbn.id in agent.plans}
        if PAIR_RESTRICTION_1 in blockers:
            row["predictor"] = _best_predictor(model, e1)
        rows.append(row)
    rows.sort(key=lambda r: (-r["probability"], -r["n_pair"], r["antecedent"]))
    return rows


def _best_predictor(model, event) -> dict | None:
    """The most reliable DBN whose consequent is ``event`` (restriction 1 needs brel > 0.75)."""
    best = max((d for d in model.dbns.values() if d.consequent == event),
               key=lambda d: (float(d.brel), -d.id), default=None)
    return None if best is None else {"id": best.id, "text": str(best),
                                      "brel": round(float(best.brel), 3)}


def _verdict(row: dict) -> str:
    from qlap.model import PAIR_EXISTS, PAIR_RESTRICTION_1

    if not row["blockers"]:
        return "passes: a DBN at the next learning step"
    if PAIR_EXISTS in row["blockers"]:  # the other rules judge new pairs only
        dbn = row["dbn"]
        return f"the DBN exists: {dbn['text']} brel {dbn['brel']:.2f}" + (
            ", a plan" if dbn["plan"] else "")
    parts = []
    for blocker in row["blockers"]:
        if blocker == PAIR_RESTRICTION_1:
            best = row["predictor"]
            parts.append("restriction 1: " + (
                f"best DBN predicting {row['antecedent']}: {best['text']} brel {best['brel']:.2f}"
                if best else f"no DBN predicts {row['antecedent']}"))
        else:
            parts.append(blocker)
    return "; ".join(parts)


def run(args: argparse.Namespace) -> int:
    if args.consequent is None and args.antecedent is None:
        raise CommandError("give --consequent or --antecedent (or both)")
    if args.top < 1:
        raise CommandError(f"--top must be at least 1, not {args.top}")
    if args.min_successes < 0:
        raise CommandError(f"--min-successes must be 0 or more, not {args.min_successes}")
    agent, path = load_agent_checkpoint(args.checkpoint)
    consequent = None if args.consequent is None else find_event(
        agent, args.consequent, "--consequent")
    antecedent = None if args.antecedent is None else find_event(
        agent, args.antecedent, "--antecedent")
    rows = judge(agent, consequent, antecedent, args.min_successes)
    p = agent.params
    if args.json:
        print(json.dumps({"checkpoint": str(path), "step": agent.t, "pairs_found": len(rows),
                          "pairs": rows[:args.top]}, indent=2, ensure_ascii=False))
        return 0
    print(f"pairs of the agent at step {agent.t} ({path}): {len(rows)} found"
          + (f", the {args.top} most probable" if len(rows) > args.top else ""))
    print(f"a pair becomes a DBN with n(E1) ≥ {p.min_antecedent_count}, n(E1 ∧ soon E2) ≥ "
          f"{p.min_pair_successes}, P(soon E2 | E1) ≥ {p.min_pair_lift} · P(soon E2) and "
          f"{p.min_pair_gain} above it, E1 a motor event or reliably predicted (brel > "
          f"{p.deterministic_reliability}), qa(E2) not closed; 'soon' is {p.soon_window} steps")
    for row in rows[:args.top]:
        side = f" ({row['side']})" if row["side"] else ""
        lift = f"{row['lift']:.1f}x" if row["lift"] is not None else "-"
        print(f"  {row['antecedent']} ⇒ {row['consequent']}{side}  n(E1) {row['n_antecedent']}"
              f"  n(E1 ∧ soon E2) {row['n_pair']}  P {row['probability']:.2f} against "
              f"{row['base_probability']:.4f} ({lift})")
        print(f"      {_verdict(row)}")
    return 0
