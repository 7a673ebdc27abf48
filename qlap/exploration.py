"""Exploration: motor babbling, the choice of an action to practise, call counters (§8).

- A :class:`Babble` gives each motor a value drawn uniformly from ``[-1, 1]`` and holds it for a
  number of steps drawn uniformly from ``babble_min_steps..babble_max_steps`` [ours], each motor
  on its own timer; the babble itself, as an exploration action, lasts such a hold too.
- :func:`choose_action` picks the action to practise: uniformly among non-motor actions
  [paper], or, as the named alternative ``"iac"``, by learning progress (Intelligent Adaptive
  Curiosity, Oudeyer et al.; the paper's §III-A [ours to specify]): each action is drawn with
  probability proportional to ``max(progress, 0) + plan_choice_floor``, where progress is the
  success rate over its last ``iac_window`` attempts minus that over the ``iac_window`` before.
- :class:`CallCounters` counts, per action, calls as an exploration action and as a subaction,
  in total and since the last snapshot (the paper's Figs. 4 and 5).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from qlap.actions import Action
from qlap.events import Event
from qlap.params import Params

EXPLORATION = "exploration"
SUBACTION = "subaction"


class UnknownActionChoice(ValueError):
    """``action_choice`` is neither ``"random"`` nor ``"iac"``."""


@dataclass
class Babble:
    """A motor babble until step ``until``; motor ``m`` holds ``commands[m]`` until ``holds[m]``.

    Each motor keeps its own hold timer (also across consecutive babbles), so the motors change
    at different steps: were they all changed at once, every change of ``u_x`` would coincide
    with one of ``u_y`` and look like a cause of ``u_y``'s effects (§3, §8 [ours]).
    """

    commands: dict[str, float]
    holds: dict[str, int]
    until: int

    def to_dict(self) -> dict:
        return {
            "kind": "babble",
            "commands": dict(self.commands),
            "holds": dict(self.holds),
            "until": self.until,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Babble:
        return cls(
            {k: float(v) for k, v in data["commands"].items()},
            {k: int(v) for k, v in data["holds"].items()},
            int(data["until"]),
        )


def _hold(params: Params, rng: np.random.Generator) -> int:
    return int(rng.integers(params.babble_min_steps, params.babble_max_steps + 1))


def refresh_babble(babble: Babble, t: int, params: Params, rng: np.random.Generator) -> None:
    """Give every motor whose hold has run out at ``t`` a new value and hold (§8)."""
    for motor in sorted(babble.commands):
        if t >= babble.holds[motor]:
            babble.commands[motor] = float(rng.uniform(-1.0, 1.0))
            babble.holds[motor] = t + _hold(params, rng)


def start_babble(
    motors: Sequence[str],
    t: int,
    params: Params,
    rng: np.random.Generator,
    previous: Babble | None = None,
) -> Babble:
    """A new babble from step ``t`` lasting a uniform hold; motors still holding a value from
    ``previous`` keep it, the others get uniform commands with uniform holds (§8)."""
    babble = Babble({m: 0.0 for m in motors}, {m: t for m in motors}, t + _hold(params, rng))
    if previous is not None:
        for motor in motors:
            if previous.holds.get(motor, t) > t:
                babble.commands[motor] = previous.commands[motor]
                babble.holds[motor] = previous.holds[motor]
    refresh_babble(babble, t, params, rng)
    return babble


class Babbler:
    """Motor babbling as in §8 from its own generator, restarted for each evaluation episode:
    ``begin(episode_seed)`` reseeds it from (``seed``, ``episode_seed``), so two babblers of
    the same seed give the same commands in the same episode (the evaluation's baseline and
    a frozen agent babbling while its task cannot start, §9)."""

    def __init__(self, motors: Sequence[str], params: Params, seed: int):
        self.motors = list(motors)
        self.params = params
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.t = 0
        self.babble: Babble | None = None

    def begin(self, episode_seed: int | None = None) -> None:
        """A new episode (from ``episode_seed``'s stream, if given)."""
        self.babble = None
        self.t = 0
        if episode_seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, int(episode_seed)]))

    def commands(self) -> dict[str, float]:
        """The next step's motor commands."""
        self.t += 1
        if self.babble is None:
            self.babble = start_babble(self.motors, self.t, self.params, self.rng)
        refresh_babble(self.babble, self.t, self.params, self.rng)
        return dict(self.babble.commands)

    def __call__(self, reading) -> dict[str, float]:
        """A policy: the reading is not looked at."""
        return self.commands()

    def to_dict(self) -> dict:
        return {
            "motors": list(self.motors),
            "seed": self.seed,
            "rng": self.rng.bit_generator.state,
            "t": self.t,
            "babble": None if self.babble is None else self.babble.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict, params: Params) -> Babbler:
        babbler = cls(data["motors"], params, int(data["seed"]))
        babbler.rng.bit_generator.state = data["rng"]
        babbler.t = int(data["t"])
        babbler.babble = None if data["babble"] is None else Babble.from_dict(data["babble"])
        return babbler


def choose_action(actions: Sequence[Action], params: Params, rng: np.random.Generator) -> Action:
    """The action to practise among ``actions`` (non-empty, non-motor), by ``action_choice``."""
    assert actions, "choose_action needs at least one action"
    if params.action_choice == "random":
        return actions[int(rng.integers(len(actions)))]
    if params.action_choice == "iac":
        progress = np.array([max(a.learning_progress(params.iac_window), 0.0) for a in actions])
        weights = progress + params.plan_choice_floor
        return actions[int(rng.choice(len(actions), p=weights / weights.sum()))]
    raise UnknownActionChoice(
        f"action_choice must be 'random' or 'iac', not {params.action_choice!r}"
    )


class Exploration:
    """What an agent explores with (§8, §9), owned here: the running babble, the previous one
    (motors still holding its values keep them), the call counters; for a frozen agent its
    task, the seed of its babbling and the babbler of the current evaluation episode.  The call
    stack (:class:`qlap.calls.CallStack`) starts and ends babbles and counts calls in it."""

    def __init__(
        self,
        counters: CallCounters | None = None,
        task: Event | None = None,
        babble_seed: int = 0,
        episode_babbler: Babbler | None = None,
    ) -> None:
        self.babble: Babble | None = None
        """The running babble, if the exploration action is one."""
        self.last_babble: Babble | None = None
        """The previous babble (its motors' holds carry over to the next, §8)."""
        self.counters = CallCounters() if counters is None else counters
        self.task = task
        """A frozen agent's task: the action it calls again and again (§9); None: it babbles."""
        self.babble_seed = int(babble_seed)
        """The seed of a frozen agent's episode babblers (the evaluation baseline's)."""
        self.episode_babbler = episode_babbler
        """A frozen agent's babbler for this evaluation episode, if one was begun."""


@dataclass
class CallCounters:
    """Calls per action name as an exploration action and as a subaction (Figs. 4, 5)."""

    total: dict[str, dict[str, int]] = field(default_factory=dict)
    interval: dict[str, dict[str, int]] = field(default_factory=dict)
    babbles_total: int = 0
    babbles_interval: int = 0

    def count(self, name: str, kind: str) -> None:
        """One call of action ``name`` as ``kind`` (``exploration`` or ``subaction``)."""
        for table in (self.total, self.interval):
            row = table.setdefault(name, {EXPLORATION: 0, SUBACTION: 0})
            row[kind] += 1

    def count_babble(self) -> None:
        self.babbles_total += 1
        self.babbles_interval += 1

    def take_interval(self) -> tuple[dict[str, dict[str, int]], int]:
        """The counts since the previous call, and start a new interval."""
        interval, babbles = self.interval, self.babbles_interval
        self.interval, self.babbles_interval = {}, 0
        return interval, babbles

    def calls(self, name: str) -> int:
        """All calls of ``name`` so far, of both kinds."""
        row = self.total.get(name)
        return 0 if row is None else row[EXPLORATION] + row[SUBACTION]

    def to_dict(self) -> dict:
        return {
            "total": self.total,
            "interval": self.interval,
            "babbles_total": self.babbles_total,
            "babbles_interval": self.babbles_interval,
        }

    @classmethod
    def from_dict(cls, data: dict) -> CallCounters:
        return cls(
            total={k: dict(v) for k, v in data["total"].items()},
            interval={k: dict(v) for k, v in data["interval"].items()},
            babbles_total=int(data["babbles_total"]),
            babbles_interval=int(data["babbles_interval"]),
        )
