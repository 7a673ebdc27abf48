"""The chain to ``qa(bang, 1)``, link by link: what the world did beside what the agent learned.

The skills that knock the block off the table form a chain (docs/results.md, *Why the task is
not learned*): the motors move the hand; the hand reaches a side of the block (contact
landmarks on ``x_rl``, ``x_lr`` and both ends of the ``y_tb`` overlap band); the hand pushes
the block (it starts moving toward an edge); the moving block crosses an edge; it falls
(``z_f'→−``); it hits the floor (``bang``).

For each link :func:`ladder` reads two things from a saved agent:

- **world**: the link measured on the raw readings of the agent's own history buffer (its last
  ``history_steps`` steps, the world's ground truth, not the agent's qualitative view) with the
  true levels of the geometry: how often the cause happened and how often the effect followed
  within ``soon_window`` steps (``max_wait`` for a push carrying the block to an edge);
- **agent**: its most reliable DBN for the link's effect (antecedent, context, brel, trials,
  created at, whether a plan, the plan's record), its landmarks against the true levels, and
  the action on the effect (success rate, status).

A link *holds* when the agent has a sufficiently deterministic DBN for it (brel > 0.75) that is
a plan (the landmark link: a landmark within :data:`LANDMARK_TOLERANCE` of each true level).
Shared by ``qlap ladder`` and ``GET /api/runs/{id}/ladder``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

HAND = 0.8
"""The hand cube's side (sim.dimensions.HAND_SIZE)."""
BLOCK_DEPTH = 1.0
"""The block's extent in y (sim.dimensions): "lined up" is 0 < y_tb < HAND + BLOCK_DEPTH."""
LANDMARK_TOLERANCE = 0.3
"""A landmark this close to a true level counts as the agent having found it (and on the side
the hand comes from, up to :data:`LEAD_TOLERANCE`)."""
APPROACH = 0.25
"""One step of the hand at full speed: a push's cause is the hand crossing this far out."""
LEAD_TOLERANCE = 2 * APPROACH + 0.05
"""A contact landmark may sit up to two hand steps before contact, on the side the hand comes
from: its crossing must precede the block's motion, not share its step (docs/algorithm.md §5)."""
APPROACH_SIDE = {("x_rl", 0.0): -1, ("x_lr", 0.0): +1, ("y_tb", 0.0): -1}
"""The side each contact level is approached from (−1: from below), for the lead tolerance."""
PUSH_HAND_BLOCK = ("x_rl", "x_lr", "y_tb")
"""The hand–block variables: a push DBN needs one in its antecedent or context."""
MIN_PLAN_SUCCESSES = 5
"""A push link holds when its DBN's plan has at least this many successes ..."""
MIN_PLAN_RATE = 0.5
"""... at a rate (successes / attempts) of at least this."""
TRUE_LEVELS = {"x_rl": (0.0,), "x_lr": (0.0,), "y_tb": (0.0, HAND + BLOCK_DEPTH)}
"""Where the hand touches a side of the block: x_rl = 0 its left side, x_lr = 0 its right side,
y_tb = 0 its near side, y_tb = 1.8 the hand past its far side (the two ends of "lined up")."""
PUSHES = (
    ("right", "e_r", "x_rl"),
    ("left", "e_l", "x_lr"),
    ("far", "e_t", "y_tb"),
)
"""(push direction, the edge distance it lowers, the hand-block variable that brings contact)."""


def ladder(agent, probe: dict | None = None) -> dict[str, Any]:
    """The ladder of a saved ``agent``: a list of links, each with ``world``, ``agent`` and
    ``holds``; ``probe``: the optional :func:`probe_bang` result, shown as the last rung."""
    readings = _history(agent)
    links = [
        _motor_link(agent, readings, "h_x", "u_x"),
        _motor_link(agent, readings, "h_y", "u_y"),
        _landmark_link(agent, readings),
        *[_push_link(agent, readings, *push) for push in PUSHES],
        *[_edge_link(agent, readings, name, edge) for name, edge, _ in PUSHES],
        _fall_link(agent, readings),
        _bang_link(agent, readings),
    ]
    first_broken = next((link["name"] for link in links if not link["holds"]), None)
    return {
        "step": agent.t,
        "dbns": len(agent.model.dbns),
        "plans": len(agent.plans),
        "landmarks": sum(len(v) for v in agent.model.landmarks().values()),
        "history_steps": int(len(readings["h_x"])) if readings else 0,
        "experience": _experience(agent, readings),
        "links": links,
        "first_broken": first_broken,
        "task": _task(agent, probe),
    }


# --- the world's side: raw readings of the history buffer ----------------------------------


def _history(agent) -> dict[str, np.ndarray]:
    """Raw readings by name (magnitudes and motors/nominals), in time order, with
    ``_replaced`` (the row is a new block's) and ``_babbled``."""
    history = agent.model.history
    _, rows = history.chronological()
    if len(rows) < 2:
        return {}
    found = {name: rows[:, j] for j, name in enumerate(history.columns)}
    aux = history.aux_rows()
    found.update({name: aux[:, j] for j, name in enumerate(history.aux_columns)})
    found["_replaced"] = history.replaced_rows()
    return found


def _experience(agent, readings: dict) -> dict | None:
    """How much of the history meets the block: steps on which the block moved on the table,
    per 10 000 steps, on babbled steps and on the agent's own (plans) apart."""
    if not readings or "e_t" not in readings:
        return None
    babbled = agent.model.history.babbled_rows()
    moved = np.zeros(len(babbled), dtype=bool)
    for _, edge, _ in PUSHES:
        moved |= (
            _direction(readings[edge], readings["_replaced"], agent.params.direction_deadband) != 0
        )
    if "z_f" in readings:
        moved &= readings["z_f"] >= 6.99

    def rate(mask: np.ndarray, what: np.ndarray = moved) -> float | None:
        return None if not mask.any() else round(10_000 * float(what[mask].mean()), 1)

    pinned = np.zeros(len(babbled), dtype=bool)  # the hand at a limit of its reach
    for spec in agent.model.specs:
        if spec["name"] in ("h_x", "h_y") and spec["name"] in readings:
            x = readings[spec["name"]]
            pinned |= (x <= spec["low"] + 0.01) | (x >= spec["high"] - 0.01)
    return {
        "babbled_steps": int(babbled.sum()),
        "own_steps": int((~babbled).sum()),
        "block_moved_per_10k_babbled": rate(babbled),
        "block_moved_per_10k_own": rate(~babbled),
        "hand_at_reach_limit_babbled": None
        if not babbled.any()
        else round(float(pinned[babbled].mean()), 3),
        "hand_at_reach_limit_own": None
        if babbled.all()
        else round(float(pinned[~babbled].mean()), 3),
    }


def _direction(x: np.ndarray, replaced: np.ndarray, deadband: float) -> np.ndarray:
    change = np.diff(x, prepend=np.nan)
    sign = np.where(np.abs(change) <= deadband, 0, np.sign(np.nan_to_num(change)))
    return np.where(np.isnan(change) | replaced, 0, sign).astype(int)


def _onsets(mask: np.ndarray) -> np.ndarray:
    return np.flatnonzero(mask & ~np.concatenate([[True], mask[:-1]]))


def _crossings(x: np.ndarray, level: float, upward: bool, replaced: np.ndarray) -> np.ndarray:
    before, after = x[:-1], x[1:]
    crossed = (before < level) & (after >= level) if upward else (before >= level) & (after < level)
    return np.flatnonzero(crossed & ~replaced[1:]) + 1


def _followed(causes: np.ndarray, effects: np.ndarray, window: int, n: int) -> dict:
    """Of the ``causes`` rows (with a whole window left), how many have an effect in
    (t, t + window]."""
    causes = causes[causes + window < n]
    if len(causes) == 0:
        return {"causes": 0, "followed": 0, "probability": None}
    marks = np.zeros(n + 1, dtype=np.int64)
    marks[1:][effects] = 1
    sums = np.cumsum(marks)
    hits = int(np.sum(sums[causes + window + 1] > sums[causes + 1]))
    return {
        "causes": int(len(causes)),
        "followed": hits,
        "probability": round(hits / len(causes), 3),
    }


def _block_starts(readings: dict, edge: str, deadband: float) -> np.ndarray:
    """Rows where the block starts moving toward ``edge`` while on the table."""
    moving = _direction(readings[edge], readings["_replaced"], deadband) == -1
    on_table = readings["z_f"] >= 6.99 if "z_f" in readings else np.ones_like(moving)
    starts = _onsets(moving)
    return starts[on_table[starts]]


# --- the agent's side ------------------------------------------------------------------------


def _best_dbn(agent, wanted, which=None) -> dict | None:
    """The agent's most reliable DBN whose consequent satisfies ``wanted`` (and that
    satisfies ``which``, if given), described."""
    dbns = [
        d for d in agent.model.dbns.values() if wanted(d.consequent) and (which is None or which(d))
    ]
    if not dbns:
        return None
    dbn = max(dbns, key=lambda d: (float(d.brel), d.total_trials, -d.id))
    found = {
        "id": dbn.id,
        "text": str(dbn),
        "context": list(dbn.context),
        "brel": round(float(dbn.brel), 3),
        "trials": int(dbn.total_trials),
        "created_at": int(dbn.created_at),
        "plan": None,
    }
    plan = agent.plans.get(dbn.id)
    if plan is not None:
        found["plan"] = {
            "successes": plan.successes,
            "attempts": plan.attempts,
            "rate": round(plan.success_rate, 3),
        }
    found["deterministic"] = bool(dbn.sufficiently_deterministic)
    return found


def _action(agent, wanted) -> dict | None:
    """The agent's best action on an event satisfying ``wanted``."""
    from qlap.actions import action_name

    actions = [a for a in agent.actions.values() if not a.motor and wanted(a.goal)]
    if not actions:
        return None
    action = max(actions, key=lambda a: (a.success_rate, a.attempts))
    return {
        "name": action_name(action.goal),
        "status": action.status(agent.params),
        "rate": round(action.success_rate, 3),
        "attempts": action.attempts,
        "plans": len(action.plans),
    }


def _direction_event(variable: str, sign: int):
    """Matches the event ``variable→−`` (sign < 0) or ``variable→+``."""
    bounds = (-math.inf, 0.0) if sign < 0 else (0.0, math.inf)

    def wanted(event) -> bool:
        return event.variable == variable and (event.low, event.high) == bounds

    return wanted


def _holds(dbn: dict | None) -> bool:
    return bool(dbn and dbn["deterministic"] and dbn["plan"] is not None)


# --- the links -------------------------------------------------------------------------------


def _motor_link(agent, readings: dict, hand: str, motor: str) -> dict:
    p = agent.params
    world = None
    if readings and motor in readings:
        replaced = readings["_replaced"]
        moving = _direction(readings[hand], replaced, p.direction_deadband) == 1
        world = _followed(
            _crossings(readings[motor], 1e-9, True, replaced),
            _onsets(moving),
            p.soon_window,
            len(moving),
        )
        world["cause"] = f"{motor} set above 0"
        world["effect"] = f"{hand}' → +"
    wanted = _direction_event(hand + "'", +1)
    dbn = _best_dbn(agent, wanted)
    return {
        "name": f"motor ⇒ hand ({motor} ⇒ {hand}'→+)",
        "world": world,
        "agent": dbn,
        "action": _action(agent, wanted),
        "holds": _holds(dbn),
    }


def _landmark_link(agent, readings: dict) -> dict:
    """The agent's landmarks nearest the true contact levels, and its skills at them: the DBN
    and action that bring the hand into contact from outside (x_rl up through its level, x_lr
    down through its level) and into the lined-up band of y_tb (between its two levels)."""
    landmarks = agent.model.landmarks()
    found, holds, nearest_of = {}, True, {}
    for name, levels in TRUE_LEVELS.items():
        own = landmarks.get(name, [])
        rows = []
        for level in levels:
            nearest = _nearest(name, level, own)
            near = _found(name, level, nearest)
            holds &= near
            nearest_of[(name, level)] = nearest if near else None
            rows.append(
                {
                    "true": level,
                    "nearest": None if nearest is None else round(nearest, 3),
                    "found": near,
                }
            )
        found[name] = {"levels": rows, "landmarks": [round(v, 3) for v in own]}
    skills = {}
    for name, low, high in _contact_intervals(landmarks, nearest_of):

        def wanted(event, name=name, low=low, high=high) -> bool:
            return (event.variable, event.low, event.high) == (name, low, high)

        dbn = _best_dbn(agent, wanted)
        skills[f"{name}→({low:.3g}, {high:.3g})"] = {"dbn": dbn, "action": _action(agent, wanted)}
    return {
        "name": "hand ⇒ contact (landmarks at the block's sides)",
        "world": {
            "true_levels": {k: list(v) for k, v in TRUE_LEVELS.items()},
            "crossings": _contact_crossings(agent, readings, nearest_of),
        },
        "agent": found,
        "skills": skills,
        "action": None,
        "holds": holds,
    }


def _nearest(name: str, level: float, landmarks: list[float]) -> float | None:
    """The agent's landmark for the true ``level`` of ``name``: the nearest on the side the
    hand comes from within :data:`LEAD_TOLERANCE` (a contact landmark should be crossed before
    contact), else the nearest of all."""
    side = APPROACH_SIDE.get((name, level))
    if side is not None:
        lead = [v for v in landmarks if 0 < (v - level) * side <= LEAD_TOLERANCE]
        if lead:
            return min(lead, key=lambda v: abs(v - level))
    return min(landmarks, key=lambda v: abs(v - level), default=None)


def _found(name: str, level: float, value: float | None) -> bool:
    """Whether ``value`` is close enough to the true ``level``: within
    :data:`LANDMARK_TOLERANCE`, or up to :data:`LEAD_TOLERANCE` on the approach side."""
    if value is None:
        return False
    side = APPROACH_SIDE.get((name, level))
    if side is not None and 0 < (value - level) * side <= LEAD_TOLERANCE:
        return True
    return abs(value - level) <= LANDMARK_TOLERANCE


def _contact_crossings(agent, readings: dict, nearest_of: dict) -> dict:
    """Per contact landmark found: its crossings toward contact with the hand lined up, and
    whether the block then started moving in a later step (within ``soon_window``), in the
    same step, or not at all (the world's truth of §5's rule that a landmark precedes its
    effect)."""
    if not readings or "y_tb" not in readings or "x_rl" not in readings:
        return {}
    p = agent.params
    replaced = readings["_replaced"]
    lined_y = (readings["y_tb"] > 0.0) & (readings["y_tb"] < HAND + BLOCK_DEPTH)
    lined_x = (readings["x_rl"] > 0.0) & (readings["x_lr"] < 0.0)
    found = {}
    for (name, level), upward, edge, lined in (
        (("x_rl", 0.0), True, "e_r", lined_y),
        (("x_lr", 0.0), False, "e_l", lined_y),
        (("y_tb", 0.0), True, "e_t", lined_x),
    ):
        mark = nearest_of.get((name, level))
        if mark is None or edge not in readings:
            continue
        causes = _crossings(readings[name], mark, upward, replaced)
        causes = causes[lined[causes]]
        starts = _block_starts(readings, edge, p.direction_deadband)
        n = len(replaced)
        causes = causes[causes + p.soon_window < n]
        is_start = np.zeros(n + 1, dtype=bool)
        is_start[starts] = True
        same = is_start[causes]
        later = np.array(
            [is_start[c + 1 : c + p.soon_window + 1].any() for c in causes], dtype=bool
        ).reshape(-1)
        found[f"{name} {mark:.3g}"] = {
            "crossings": int(len(causes)),
            "followed_later": int((later & ~same).sum()),
            "same_step": int(same.sum()),
            "not_followed": int((~later & ~same).sum()),
        }
    return found


def _contact_intervals(landmarks: dict, nearest_of: dict) -> list[tuple[str, float, float]]:
    """The qualitative values a push starts from: x_rl just above its contact landmark, x_lr
    just below its one, y_tb between its two (or just above the near one)."""
    found = []
    for name, level, above in (("x_rl", 0.0, True), ("x_lr", 0.0, False), ("y_tb", 0.0, True)):
        mark = nearest_of.get((name, level))
        if mark is None:
            continue
        own = sorted(landmarks.get(name, []))
        i = own.index(mark)
        if name == "y_tb" and nearest_of.get((name, HAND + BLOCK_DEPTH)) is not None:
            found.append((name, mark, nearest_of[(name, HAND + BLOCK_DEPTH)]))
        elif above:
            found.append((name, mark, own[i + 1] if i + 1 < len(own) else math.inf))
        else:
            found.append((name, own[i - 1] if i > 0 else -math.inf, mark))
    return found


def _push_link(agent, readings: dict, direction: str, edge: str, contact: str) -> dict:
    """The hand crossing into contact, lined up, ⇒ the block starts moving toward ``edge``.

    The agent's side is its best push DBN with a hand–block variable in its antecedent or
    context (:func:`_push_holds` says when the link holds), the trials of it that were lined
    up, and the lined-up approaches of the world's side split into babbled and own steps."""
    p = agent.params
    world = None
    if readings and contact in readings and edge in readings:
        replaced = readings["_replaced"]
        if direction == "right":
            causes = _crossings(readings["x_rl"], -APPROACH, True, replaced)
            lined_up = (readings["y_tb"] > 0.0) & (readings["y_tb"] < HAND + BLOCK_DEPTH)
        elif direction == "left":
            causes = _crossings(readings["x_lr"], APPROACH, False, replaced)
            lined_up = (readings["y_tb"] > 0.0) & (readings["y_tb"] < HAND + BLOCK_DEPTH)
        else:
            causes = _crossings(readings["y_tb"], -APPROACH, True, replaced)
            lined_up = (readings["x_rl"] > 0.0) & (readings["x_lr"] < 0.0)
        causes = causes[lined_up[causes]]
        world = _followed(
            causes,
            _block_starts(readings, edge, p.direction_deadband),
            p.soon_window,
            len(replaced),
        )
        world["cause"] = f"the hand comes within {APPROACH} of the block's side, lined up"
        world["effect"] = f"the block starts moving toward the {direction} edge ({edge}'→−)"
        babbled = agent.model.history.babbled_rows()
        for kind, mask in (("babbled", babbled), ("own", ~babbled)):
            held = int(mask.sum())
            world[f"approaches_{kind}"] = int(mask[causes].sum())
            world[f"approaches_{kind}_per_40k"] = (
                None if held == 0 else round(40_000 * float(mask[causes].sum()) / held, 1)
            )
    wanted = _direction_event(edge + "'", -1)

    def hand_block(dbn) -> bool:
        return dbn.antecedent.variable in PUSH_HAND_BLOCK or bool(
            set(dbn.context) & set(PUSH_HAND_BLOCK)
        )

    dbn = _best_dbn(agent, wanted, hand_block)
    if dbn is not None:
        dbn["lined_up"] = _lined_up_trials(agent, dbn["id"], direction)
    return {
        "name": f"contact ⇒ block moves {direction} ({edge}'→−)",
        "world": world,
        "agent": dbn,
        "any_dbn": _best_dbn(agent, wanted),
        "action": _action(agent, wanted),
        "holds": _push_holds(dbn),
    }


def _push_holds(dbn: dict | None) -> bool:
    """A push DBN (hand–block antecedent or context) above 0.75 whose plan succeeded at least
    :data:`MIN_PLAN_SUCCESSES` times at a rate of at least :data:`MIN_PLAN_RATE`."""
    if dbn is None or not _holds(dbn):
        return False
    plan = dbn["plan"]
    return plan["successes"] >= MIN_PLAN_SUCCESSES and plan["successes"] >= (
        MIN_PLAN_RATE * plan["attempts"]
    )


def _lined_up_trials(agent, dbn_id: int, direction: str) -> dict | None:
    """Of a DBN's buffered trials (its last ``landmark_samples``), those that started with the
    hand lined up with the block (the world's truth, from the readings at the antecedent), and
    how many of them succeeded."""
    model = agent.model
    dbn = model.dbns[dbn_id]
    samples, labels = dbn.filled_samples()
    names = model.learnable
    if len(labels) == 0 or "y_tb" not in names or "x_rl" not in names:
        return None
    if direction in ("right", "left"):
        y = samples[:, names.index("y_tb")]
        lined = (y > 0.0) & (y < HAND + BLOCK_DEPTH)
    else:
        lined = (samples[:, names.index("x_rl")] > 0.0) & (samples[:, names.index("x_lr")] < 0.0)
    return {
        "buffered": int(len(labels)),
        "lined_up": int(lined.sum()),
        "lined_up_successes": int(labels[lined].sum()),
    }


def _edge_link(agent, readings: dict, direction: str, edge: str) -> dict:
    """A push near an edge ⇒ the block's side passes the edge (``edge`` falls below 0)."""
    p = agent.params
    world = None
    if readings and edge in readings:
        starts = _block_starts(readings, edge, p.direction_deadband)
        starts = starts[readings[edge][starts] < 1.0]
        crossed = _crossings(readings[edge], 0.0, False, readings["_replaced"])
        world = _followed(starts, crossed, p.max_wait, len(readings[edge]))
        world["cause"] = f"the block starts moving toward the {direction} edge under 1 unit from it"
        world["effect"] = f"its side passes the edge ({edge} < 0)"

    def wanted(event) -> bool:
        return event.variable == edge and event.high <= 0.0 and math.isfinite(event.high)

    dbn = _best_dbn(agent, wanted)
    return {
        "name": f"block moves ⇒ crosses the {direction} edge ({edge} → below 0)",
        "world": world,
        "agent": dbn,
        "action": _action(agent, wanted),
        "holds": _holds(dbn),
    }


def _fall_link(agent, readings: dict) -> dict:
    p = agent.params
    world = None
    if readings and "z_f" in readings:
        replaced = readings["_replaced"]
        falling = _onsets(_direction(readings["z_f"], replaced, p.direction_deadband) == -1)
        causes = np.concatenate(
            [
                _crossings(readings[edge], 0.0, False, replaced)
                for _, edge, _ in PUSHES
                if edge in readings
            ]
        )
        world = _followed(np.sort(causes), falling, p.max_wait, len(replaced))
        world["cause"] = "a side of the block passes an edge"
        world["effect"] = "the block starts to fall (z_f'→−)"
    wanted = _direction_event("z_f'", -1)
    dbn = _best_dbn(agent, wanted)
    return {
        "name": "crosses an edge ⇒ falls (z_f'→−)",
        "world": world,
        "agent": dbn,
        "action": _action(agent, wanted),
        "holds": _holds(dbn),
    }


def _bang_link(agent, readings: dict) -> dict:
    p = agent.params
    world = None
    if readings and "z_f" in readings and "bang" in readings:
        replaced = readings["_replaced"]
        falling = _onsets(_direction(readings["z_f"], replaced, p.direction_deadband) == -1)
        bangs = _onsets(readings["bang"] > 0.5)
        world = _followed(falling, bangs, p.soon_window, len(replaced))
        world["cause"] = "the block starts to fall (z_f'→−)"
        world["effect"] = "it hits the floor (bang)"

    def wanted(event) -> bool:
        return event.variable == "bang" and event.low == 1.0

    dbn = _best_dbn(agent, wanted)
    return {
        "name": "falls ⇒ bang",
        "world": world,
        "agent": dbn,
        "action": _action(agent, wanted),
        "holds": _holds(dbn),
    }


# --- the task ----------------------------------------------------------------------------------


def _task(agent, probe: dict | None) -> dict:
    from qlap.actions import action_name

    bang = next(
        (a for a in agent.actions.values() if a.goal.variable == "bang" and a.goal.low == 1.0), None
    )
    found: dict[str, Any] = {"action": "qa(bang, 1)", "exists": bang is not None}
    if bang is not None:
        found.update(
            name=action_name(bang.goal),
            status=bang.status(agent.params),
            rate=round(bang.success_rate, 3),
            plans=[str(agent.model.dbns[p]) for p in bang.plans if p in agent.model.dbns],
        )
    if probe is not None:
        found["probe"] = probe
    return found


def probe_bang(agent, world, episodes: int, seed: int, max_steps: int = 300) -> dict | None:
    """``qa(bang, 1)`` in ``episodes`` episodes against a babbling copy in the same episodes
    (the evaluation's pairing), as rewards: −0.01 a step and +10 on success (§9)."""
    from qlap.evaluation import probe

    if agent.action("qa(bang, 1)") is None:
        return None
    result = probe(agent, world, "qa(bang, 1)", episodes, max_steps, seed)

    def rewards(steps) -> list[float]:
        return [-0.01 * max_steps if s is None else -0.01 * (s + 1) + 10.0 for s in steps]

    own, babble = rewards(result.goal_steps), rewards(result.baseline_goal_steps)
    return {
        "episodes": episodes,
        "reached": result.reached(result.goal_steps),
        "baseline_reached": result.reached(result.baseline_goal_steps),
        "reward": round(float(np.mean(own)), 3),
        "baseline_reward": round(float(np.mean(babble)), 3),
        "paired_difference": round(float(np.mean(np.subtract(own, babble))), 3),
    }
