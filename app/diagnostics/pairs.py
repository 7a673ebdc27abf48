"""Why a DBN has not formed: a saved agent's pair statistics judged by the rules of §3.

The pairs ``E1 ⇒ E2`` in an agent's statistics for a consequent (or from an antecedent), with
their counts and the rules that keep each from becoming a DBN at the next learning step
(:meth:`qlap.model.Model.pair_blockers`, the code ``learn_dbns`` runs). Where restriction 1
blocks a pair, the most reliable DBN predicting ``E1`` is named, so the chain can be followed
down. Shared by ``qlap pairs`` and ``GET /api/runs/{id}/pairs``.
"""

from __future__ import annotations

from typing import Any


class UnknownEventError(ValueError):
    """The text names no event the agent knows; the message lists the ones it does.
    ``role``: ``"consequent"`` or ``"antecedent"`` when :func:`report` looked it up."""

    role: str | None = None


def normalise(text: str) -> str:
    """An event's text, compared without spaces and with ASCII spellings allowed."""
    text = "".join(text.split())
    for ascii_form, symbol in (("->", "→"), ("−", "-"), ("inf", "∞")):
        text = text.replace(ascii_form, symbol)
    return text


def find_event(agent, text: str) -> int:
    """The id of the event ``text`` names (``bang→1``, ``e_r'->-``, ``qa(bang, 1)``)."""
    from qlap.actions import action_name

    wanted = normalise(text)
    table = agent.model.events
    for event_id in range(len(table)):
        event = table[event_id]
        if wanted in (normalise(str(event)), normalise(action_name(event))):
            return event_id
    variable = text.removeprefix("qa(").replace("->", "→").split("→")[0].split(",")[0].strip()
    same = sorted(
        {
            str(table[i])
            for i in range(len(table))
            if table[i].variable == variable and agent.model.exists(table[i])
        }
    )
    known = (
        f"its events on {variable}: {', '.join(same)}"
        if same
        else (f"it has no variable {variable!r}; its variables: " + ", ".join(agent.model.order))
    )
    raise UnknownEventError(f"the agent at step {agent.t} has no event {text!r}; {known}")


def judge(
    agent, consequent: int | None, antecedent: int | None, min_successes: int = 1
) -> list[dict[str, Any]]:
    """Every pair in the agent's statistics with that consequent and/or antecedent, with its
    counts, the rules that block it and a verdict in words, most probable first."""
    from qlap.discovery import PAIR_EXISTS, PAIR_RESTRICTION_1

    model = agent.model
    predicted = {d.consequent for d in model.dbns.values() if d.sufficiently_deterministic}
    rows = []
    for pair in model.pairs.candidates():
        e2_id = pair.consequent
        if consequent is not None and e2_id != consequent:
            continue
        if antecedent is not None and pair.antecedent != antecedent:
            continue
        if pair.successes < min_successes:
            continue
        e1, e2 = model.events[pair.antecedent], model.events[e2_id]
        blockers = model.discovery.pair_blockers(pair, e1, e2, predicted, agent.is_closed)
        row: dict[str, Any] = {
            "antecedent": str(e1),
            "consequent": str(e2),
            "side": None
            if pair.consequent >= 0
            else ("from above" if (-pair.consequent - 1) % 2 else "from below"),
            "n_antecedent": pair.antecedent_count,
            "n_pair": pair.successes,
            "probability": round(pair.probability, 4),
            "base_probability": round(pair.base_probability, 5),
            "lift": round(pair.probability / pair.base_probability, 2)
            if pair.base_probability > 0
            else None,
            "blockers": blockers,
        }
        if PAIR_EXISTS in blockers:
            dbn = model.dbn_for(e1, e2)
            row["dbn"] = {
                "id": dbn.id,
                "text": str(dbn),
                "brel": round(float(dbn.brel), 3),
                "plan": dbn.id in agent.plans,
            }
        if PAIR_RESTRICTION_1 in blockers:
            row["predictor"] = _best_predictor(model, e1)
        row["verdict"] = verdict(row)
        rows.append(row)
    rows.sort(key=lambda r: (-r["probability"], -r["n_pair"], r["antecedent"]))
    return rows


def report(
    agent,
    consequent: str | None = None,
    antecedent: str | None = None,
    top: int = 25,
    min_successes: int = 1,
) -> dict[str, Any]:
    """The JSON answer: the agent's step, the rules' thresholds, the ``top`` pairs."""
    consequent, antecedent = consequent or None, antecedent or None  # "" as not given
    if consequent is None and antecedent is None:
        raise UnknownEventError("give a consequent or an antecedent (or both)")
    e2 = _find(agent, consequent, "consequent")
    e1 = _find(agent, antecedent, "antecedent")
    rows = judge(agent, e2, e1, min_successes)
    p = agent.params
    return {
        "step": agent.t,
        "rules": {
            "min_antecedent_count": p.min_antecedent_count,
            "min_pair_successes": p.min_pair_successes,
            "min_pair_lift": p.min_pair_lift,
            "min_pair_gain": p.min_pair_gain,
            "deterministic_reliability": p.deterministic_reliability,
            "soon_window": p.soon_window,
        },
        "pairs_found": len(rows),
        "pairs": rows[:top],
    }


def _find(agent, text: str | None, role: str) -> int | None:
    if text is None:
        return None
    try:
        return find_event(agent, text)
    except UnknownEventError as error:
        error.role = role
        raise


def _best_predictor(model, event) -> dict | None:
    """The most reliable DBN whose consequent is ``event`` (restriction 1 needs brel > 0.75)."""
    best = max(
        (d for d in model.dbns.values() if d.consequent == event),
        key=lambda d: (float(d.brel), -d.id),
        default=None,
    )
    return (
        None
        if best is None
        else {"id": best.id, "text": str(best), "brel": round(float(best.brel), 3)}
    )


def verdict(row: dict[str, Any]) -> str:
    """What keeps the pair out, in words (an existing DBN is shown alone)."""
    from qlap.discovery import PAIR_EXISTS, PAIR_RESTRICTION_1

    if not row["blockers"]:
        return "passes: a DBN at the next learning step"
    if PAIR_EXISTS in row["blockers"]:  # the other rules judge new pairs only
        dbn = row["dbn"]
        return f"the DBN exists: {dbn['text']} brel {dbn['brel']:.2f}" + (
            ", a plan" if dbn["plan"] else ""
        )
    parts = []
    for blocker in row["blockers"]:
        if blocker == PAIR_RESTRICTION_1:
            best = row["predictor"]
            parts.append(
                "restriction 1: "
                + (
                    f"best DBN predicting {row['antecedent']}: {best['text']} "
                    f"brel {best['brel']:.2f}"
                    if best
                    else f"no DBN predicts {row['antecedent']}"
                )
            )
        else:
            parts.append(blocker)
    return "; ".join(parts)
