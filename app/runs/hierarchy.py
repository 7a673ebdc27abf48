"""The learned structure as a hierarchy to read: actions, their plans, each plan's DBN and the
subaction it calls.

:func:`hierarchy` takes the structure a run logs (``Agent.structure()``: lists of actions,
plans and DBNs that name each other) and nests it: each non-motor action with its plans; each
plan with its DBN (antecedent ⇒ consequent, context, brel, created at) and the name of the
action that brings about its antecedent (its *subaction*, itself an entry of the list, so a
view can follow the hierarchy down).  :data:`GLOSSARY` says what each variable measures.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

GLOSSARY = {
    "u_x": "motor: the hand's velocity command left (−) / right (+), in [−1, 1]",
    "u_y": "motor: the hand's velocity command toward (−) / away from (+) the robot",
    "h_x": "the hand's position left–right",
    "h_y": "the hand's position near–far",
    "x_rl": "the hand's right side minus the block's left side (0: touching it from the left)",
    "x_lr": "the hand's left side minus the block's right side (0: touching it from the right)",
    "y_tb": "the hand's far side minus the block's near side (0: touching it from the front)",
    "z_f": "the height of the block's lowest point above the floor (7: on the table)",
    "bang": "1 while the block touches the floor (it fell off the table)",
    "e_l": "the block's left side minus the table's left edge",
    "e_r": "the table's right edge minus the block's right side",
    "e_t": "the table's far edge minus the block's far side",
}
"""What each variable measures; ``v'`` is the direction of change of ``v`` (+, 0, −)."""


def hierarchy(structure: Mapping[str, Any]) -> dict[str, Any]:
    """Each non-motor action with its plans nested, each plan with its DBN and subaction."""
    dbns = {int(d["id"]): d for d in structure.get("dbns") or []}
    plans = {int(p["id"]): p for p in structure.get("plans") or []}
    actions = list(structure.get("actions") or [])
    names = {str(a["name"]) for a in actions}
    nested = []
    for action in actions:
        if action.get("motor"):
            continue
        entry = {k: action.get(k) for k in _ACTION_KEYS}
        entry["plans"] = [
            _plan(plan_id, plans.get(int(plan_id)), dbns.get(int(plan_id)), names)
            for plan_id in action.get("plans") or []
        ]
        nested.append(entry)
    motors = sorted(str(a["name"]) for a in actions if a.get("motor"))
    return {"actions": nested, "motor_actions": motors, "glossary": GLOSSARY}


_ACTION_KEYS: tuple[str, ...] = (
    *("name", "event", "variable", "status", "rate", "attempts", "successes"),
    *("created_at", "calls"),
)


def _plan(plan_id: Any, plan: Mapping | None, dbn: Mapping | None, names: set[str]) -> dict:
    plan = plan or {}
    antecedent = plan.get("antecedent")
    return {
        "id": int(plan_id),
        "subaction": antecedent if antecedent in names else None,
        "antecedent_action": antecedent,
        "context": plan.get("context", []),
        "rate": plan.get("rate"),
        "attempts": plan.get("attempts"),
        "successes": plan.get("successes"),
        "created_at": plan.get("created_at"),
        "dbn": None
        if dbn is None
        else {
            k: dbn.get(k)
            for k in ("id", "antecedent", "consequent", "context", "brel", "created_at")
        },
    }
