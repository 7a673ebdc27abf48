"""How an agent spends its own steps: what its call stack is doing, where its hand is.

An agent meets the block only where its hand goes. This runs an agent (the world and agent of
``qlap run --seed``) and, on each of its own steps (not babbled) after ``since``, records the
top frame of its call stack — choosing a subaction, waiting for a subaction, or waiting for its
goal after the antecedent happened — the goal's variable, whether that variable is changing
(for a magnitude goal: is the wait making progress?), and whether the hand is pressed against a
reach limit. The world's truth beside it: how often the block moved on those steps.
"""

from __future__ import annotations

from collections import Counter

LIMIT_MARGIN = 0.05
"""The hand is at a reach limit within this of it (the world's units)."""


def _at_limit(reading, reach_x, reach_y) -> bool:
    x, y = reading["h_x"], reading["h_y"]
    return (
        min(abs(x - reach_x[0]), abs(x - reach_x[1])) < LIMIT_MARGIN
        or min(abs(y - reach_y[0]), abs(y - reach_y[1])) < LIMIT_MARGIN
    )


def _state(frame) -> str:
    if frame.waiting:
        return "waiting for its goal"
    if frame.pending is not None:
        return "running a subaction"
    return "choosing"


def practice(seed: int, steps: int, since: int, params) -> dict:
    """Run one agent ``steps`` steps and describe its own steps after ``since``."""
    from qlap.agent import Agent
    from qlap.qualitative import MAGNITUDE, direction_name
    from sim.dimensions import REACH_X, REACH_Y
    from sim.world import World

    world = World(seed=seed)
    reading = world.reset(seed=seed)
    agent = Agent(world.variables, params, seed=seed)
    own = at_limit = moved = moved_at_limit = 0
    states: Counter = Counter()
    goals: Counter = Counter()
    progress: Counter = Counter()
    for t in range(1, steps + 1):
        command = agent.step(reading)
        counted = t > since and agent.babble is None and bool(agent.stack)
        if counted:
            top = agent.stack[-1]
            pinned = _at_limit(reading, REACH_X, REACH_Y)
            own += 1
            at_limit += pinned
            states[(_state(top), pinned)] += 1
            goals[top.goal.variable] += 1
            variable = agent.model.variables.get(top.goal.variable)
            if top.waiting and variable is not None and variable.kind == MAGNITUDE:
                direction = direction_name(top.goal.variable)
                still = agent.model.variables[direction].index(0.0)
                changing = agent.model.value(direction) != still
                progress[("changing" if changing else "at rest", pinned)] += 1
        blocks = world.blocks_replaced
        before = world.block_moved_steps
        reading = world.step(command)
        if counted and world.block_moved_steps > before and world.blocks_replaced == blocks:
            moved += 1
            moved_at_limit += pinned
    share = (lambda n: round(n / own, 3)) if own else (lambda n: 0.0)
    return {
        "seed": seed,
        "steps": steps,
        "since": since,
        "own_steps": own,
        "hand_at_limit": share(at_limit),
        "block_moved_per_10k_own_steps": round(10_000 * moved / own, 1) if own else 0.0,
        "block_moved_at_limit": moved_at_limit,
        "top_frame": {
            f"{state}{' (hand at a limit)' if pinned else ''}": share(n)
            for (state, pinned), n in sorted(states.items(), key=lambda item: -item[1])
        },
        "goal_variables": {name: share(n) for name, n in goals.most_common(8)},
        "magnitude_waits": {
            f"goal variable {kind}{' (hand at a limit)' if pinned else ''}": share(n)
            for (kind, pinned), n in sorted(progress.items(), key=lambda item: -item[1])
        },
    }
