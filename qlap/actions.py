"""Qualitative actions ``qa(v, q)``: try to make the event ``v→q`` happen (§6).

Motor actions exist from the start, one for every motor value, and succeed at once by setting
the motor.  Every other action is created with its first plan.  An action's status is *closed*
when its success rate is at least ``closed_success_rate``, else *full* when it has ``max_plans``
plans, else *open* [paper].

Names.  An action is named ``qa(variable, value)`` where the value is a point ``L`` (a landmark,
or a nominal code: ``qa(bang, 1)``) or an open interval ``(low, high)`` with ``-∞``/``+∞`` for
the unbounded ends: ``qa(u_x, (0, +∞))``, ``qa(x_rl, (0.02, +∞))``, ``qa(h_x', (-∞, 0))``.
Numbers are written with ``format(x, ".4g")``.  The name is derived from the goal event, so it
survives new landmarks elsewhere on the variable just as the event does (§2).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from qlap.events import Event
from qlap.params import Params

OPEN = "open"
FULL = "full"
CLOSED = "closed"
STATUSES = (OPEN, FULL, CLOSED)

BANG_ACTION = "qa(bang, 1)"
"""The name of ``qa(bang, true)``, the action the evaluation calls (§9)."""

HAND_BLOCK_VARIABLES = ("x_rl", "x_lr", "y_tb")
"""Variables that place the hand relative to the block (the paper's Fig. 5)."""


def format_number(x: float) -> str:
    """A bound as written in action names: ``-∞``, ``+∞`` or ``format(x, ".4g")``."""
    if math.isinf(x):
        return "+∞" if x > 0 else "-∞"
    text = format(x, ".4g")
    return "0" if text == "-0" else text


def format_value(low: float, high: float) -> str:
    """A qualitative value as written in action names: ``L`` or ``(low, high)``."""
    if low == high:
        return format_number(low)
    return f"({format_number(low)}, {format_number(high)})"


def action_name(goal: Event) -> str:
    """The name of the action whose goal is ``goal``: ``qa(variable, value)`` (module docstring)."""
    return f"qa({goal.variable}, {format_value(goal.low, goal.high)})"


def is_hand_block_action(name: str, include_directions: bool = False) -> bool:
    """True for an action with a goal on ``x_rl``, ``x_lr`` or ``y_tb`` (the paper's Fig. 5).

    With ``include_directions`` the directions of change (``x_rl'`` ...) count as well.
    """
    variable = name[3:].split(", ", 1)[0]
    base = variable[:-1] if include_directions and variable.endswith("'") else variable
    return base in HAND_BLOCK_VARIABLES


def hand_block_actions(names: Iterable[str], include_directions: bool = False) -> list[str]:
    """The hand-relative-to-block actions among ``names``, sorted (the paper's Fig. 5)."""
    return sorted(n for n in names if is_hand_block_action(n, include_directions))


@dataclass
class Action:
    """One qualitative action ``qa(v, q)`` with its plans and success estimate (§6).

    ``plans`` holds the ids of its plans (each plan has the id of its DBN).  ``outcomes`` keeps
    the most recent attempts (1 success, 0 failure) for IAC's learning progress (§8).
    """

    goal: Event
    motor: bool
    created_at: int = 0
    success_rate: float = 0.5
    attempts: int = 0
    successes: int = 0
    plans: list[int] = field(default_factory=list)
    outcomes: deque[int] = field(default_factory=lambda: deque(maxlen=40))

    @property
    def name(self) -> str:
        return action_name(self.goal)

    def status(self, params: Params) -> str:
        """``closed``, ``full`` or ``open`` (§6, restriction 3 [paper])."""
        if self.motor or self.success_rate >= params.closed_success_rate:
            return CLOSED
        if len(self.plans) >= params.max_plans:
            return FULL
        return OPEN

    def accepts_plans(self, params: Params) -> bool:
        """Closed and full actions take no new plans (§6)."""
        return not self.motor and self.status(params) == OPEN

    def record(self, success: bool, params: Params) -> None:
        """Update the exponentially weighted success rate with one attempt (§6)."""
        self.attempts += 1
        self.successes += int(success)
        self.success_rate += params.success_rate_decay * (float(success) - self.success_rate)
        if self.outcomes.maxlen != 2 * params.iac_window:
            self.outcomes = deque(self.outcomes, maxlen=2 * params.iac_window)
        self.outcomes.append(int(success))

    def reliably_achievable(self, params: Params) -> bool:
        """Restriction 2 [paper]: success rate ≥ ``min_achievable_rate`` over enough attempts."""
        if self.motor:
            return True
        return (
            self.attempts >= params.min_context_count
            and self.success_rate >= params.min_achievable_rate
        )

    def learning_progress(self, window: int) -> float:
        """IAC's learning progress: recent success minus the success just before (§8 [ours])."""
        recent = list(self.outcomes)[-2 * window :]
        if len(recent) < 2 * window:
            half = len(recent) // 2
            if half == 0:
                return 0.0
            return sum(recent[half:]) / (len(recent) - half) - sum(recent[:half]) / half
        return sum(recent[window:]) / window - sum(recent[:window]) / window

    def to_dict(self) -> dict:
        """A JSON-ready dict (checkpoints)."""
        return {
            "goal": event_to_list(self.goal),
            "motor": self.motor,
            "created_at": self.created_at,
            "success_rate": self.success_rate,
            "attempts": self.attempts,
            "successes": self.successes,
            "plans": list(self.plans),
            "outcomes": list(self.outcomes),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Action:
        action = cls(
            goal=event_from_list(data["goal"]),
            motor=bool(data["motor"]),
            created_at=int(data["created_at"]),
            success_rate=float(data["success_rate"]),
            attempts=int(data["attempts"]),
            successes=int(data["successes"]),
            plans=[int(p) for p in data["plans"]],
        )
        action.outcomes.extend(int(o) for o in data["outcomes"])
        return action


def event_to_list(event: Event) -> list:
    """An event as strict-JSON ``[variable, low, high]`` (infinities as strings)."""
    return event.to_json()


def event_from_list(data: list) -> Event:
    return Event.from_json(data)
