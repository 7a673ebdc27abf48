"""The evaluation task: hit the block onto the floor (§9; the paper's §IV-B).

A frozen copy of the agent (it acts but does not learn) is tested on ``episodes`` episodes of at
most ``max_steps`` steps; each step costs ``-0.01`` and success earns ``+10``, so an episode that
succeeds at step ``n`` scores ``10 - 0.01 n`` and one that never does scores ``-0.01 max_steps``.
Every episode resets the world (block and hand at random) with a seed drawn from the
evaluation's own generator; it ends as soon as the block reaches the floor (``bang``) and, with
an :class:`EndWhenMoved` rule (the paper's "each episode lasted for 300 timesteps or until the
block was moved"), also once the block has moved and come to rest again without falling: one
stroke per episode.

The frozen agent calls ``qa(bang, 1)`` again and again; where it has no such action, or while
none of its plans can start, it babbles, which is also the random baseline reported beside it.
Both babble from the same stream in each episode (:class:`qlap.exploration.Babbler`), so an
episode in which the task never starts is the baseline's, and ``paired_difference`` measures
the skill alone.  The baseline depends on the seed only,
not on the agent, so a caller evaluating the same agent lineage repeatedly may pass the previous
result's baseline back in (``baseline=``) instead of paying for it again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from qlap.actions import BANG_ACTION
from qlap.exploration import Babbler
from qlap.params import Params

STEP_REWARD = -0.01
SUCCESS_REWARD = 10.0
TASK_VARIABLE = "bang"


@dataclass(frozen=True)
class Episodes:
    """The outcome of a set of episodes: reward and length of each."""

    rewards: tuple[float, ...]
    steps: tuple[int, ...]
    successes: int
    calls: tuple[int, ...] = ()  # per episode, calls of the task action (empty: not counted)

    @property
    def mean(self) -> float:
        return float(np.mean(self.rewards)) if self.rewards else 0.0

    @property
    def stderr(self) -> float:
        if len(self.rewards) < 2:
            return 0.0
        return float(np.std(self.rewards, ddof=1) / math.sqrt(len(self.rewards)))

    @property
    def success_rate(self) -> float:
        return self.successes / len(self.rewards) if self.rewards else 0.0


@dataclass(frozen=True)
class EvaluationResult:
    """An evaluation of an agent at step ``step`` beside the babbling baseline (§9)."""

    step: int
    episodes: int
    mean_reward: float
    stderr: float
    success_rate: float
    rewards: tuple[float, ...]
    steps: tuple[int, ...]
    baseline_mean_reward: float
    baseline_stderr: float
    baseline_success_rate: float
    baseline_rewards: tuple[float, ...]
    has_task_action: bool
    seed: int
    episode_end: str = "task"  # "moved": the paper's one-stroke episodes (EndWhenMoved)
    task_calls: tuple[int, ...] = ()
    """Per episode, how often the frozen agent called the task action (it babbles while no
    plan of it can start): a success in an episode with no call is babbling's, not the skill's."""

    @property
    def paired_difference(self) -> tuple[float, float]:
        """Mean and standard error over episodes of (reward − the baseline's reward in the
        same episode): the two policies share each episode's start and babble stream, so an
        episode in which the task never starts adds 0."""
        if len(self.rewards) != len(self.baseline_rewards) or not self.rewards:
            return float("nan"), float("nan")
        diff = np.subtract(self.rewards, self.baseline_rewards)
        if len(diff) < 2:
            return float(diff.mean()), 0.0
        return float(diff.mean()), float(np.std(diff, ddof=1) / math.sqrt(len(diff)))

    @property
    def called_episodes(self) -> int:
        """Episodes in which the task action was called at least once."""
        return sum(c > 0 for c in self.task_calls)

    @property
    def called_successes(self) -> int:
        """Successful episodes in which the task action was called."""
        return sum(c > 0 and r > 0 for c, r in zip(self.task_calls, self.rewards, strict=False))

    def to_dict(self) -> dict:
        """A JSON-ready dict."""
        data = asdict(self)
        for key in ("rewards", "steps", "baseline_rewards", "task_calls"):
            data[key] = list(data[key])
        data["called_episodes"] = self.called_episodes
        data["called_successes"] = self.called_successes
        difference, stderr = self.paired_difference
        data["paired_difference"] = None if math.isnan(difference) else difference
        data["paired_stderr"] = None if math.isnan(stderr) else stderr
        return data

    @property
    def baseline(self) -> Episodes:
        successes = round(self.baseline_success_rate * len(self.baseline_rewards))
        return Episodes(self.baseline_rewards, (), successes)


def episode_reward(success_step: int | None, max_steps: int) -> float:
    """``10 - 0.01 n`` when the task is done at step ``n``, else ``-0.01 max_steps`` (§9;
    ``max_steps`` is then the episode's length)."""
    if success_step is None:
        return STEP_REWARD * max_steps
    return SUCCESS_REWARD + STEP_REWARD * success_step


def task_done(reading: Mapping[str, float]) -> bool:
    """The block touches the floor: the world's ``bang`` reading is true."""
    return reading.get(TASK_VARIABLE, 0.0) >= 0.5


class EndWhenMoved:
    """The paper's episode end (§IV-B): the episode is over, failed, once any of ``variables``
    (readings that only the block's motion changes) moved by more than ``tolerance`` in a step
    and then stayed within it for ``rest_steps`` steps in a row, the block on the table.  A
    block pushed over an edge keeps moving until it lands: that stroke is a success."""

    name = "moved"

    def __init__(self, variables: Sequence[str], tolerance: float = 0.02, rest_steps: int = 10):
        if rest_steps < 1:
            raise ValueError(f"rest_steps must be at least 1, not {rest_steps}")
        self.variables = tuple(variables)
        self.tolerance = tolerance
        self.rest_steps = rest_steps
        self.moved = False
        self.still = 0

    def begin(self) -> None:
        self.moved, self.still = False, 0

    def __call__(self, before: Mapping[str, float], after: Mapping[str, float]) -> bool:
        """Whether the episode ends (failed) after this step."""
        if any(
            abs(after[k] - before[k]) > self.tolerance
            for k in self.variables
            if k in after and k in before
        ):
            self.moved, self.still = True, 0
            return False
        if self.moved:
            self.still += 1
        return self.moved and self.still >= self.rest_steps


def episode_end_name(end: EndWhenMoved | None) -> str:
    """``"moved"`` for the paper's one-stroke episodes, ``"task"`` for episodes that end only
    on success or after ``max_steps``."""
    return "task" if end is None else end.name


def play_episode(
    world,
    episode_seed: int,
    begin: Callable[[int], None],
    policy: Callable[[Mapping[str, float]], Mapping[str, float]],
    max_steps: int,
    stop: Callable[[int, Mapping[str, float], Mapping[str, float]], bool] | None = None,
) -> int:
    """One episode: reset ``world`` with ``episode_seed``, call ``begin(episode_seed)``, then
    step it with ``policy`` for at most ``max_steps`` steps; ``stop(n, before, after)`` after
    step ``n`` may end it early.  Returns the steps taken."""
    reading = world.reset(seed=episode_seed)
    begin(episode_seed)
    for n in range(1, max_steps + 1):
        before, reading = reading, world.step(policy(reading))
        if stop is not None and stop(n, before, reading):
            return n
    return max_steps


def run_episodes(
    policy: Callable[[Mapping[str, float]], Mapping[str, float]],
    begin: Callable[[int], None],
    world,
    episode_seeds: Sequence[int],
    max_steps: int,
    end: EndWhenMoved | None = None,
    calls: Callable[[], int] | None = None,
) -> Episodes:
    """Run ``policy`` for one episode per seed; ``begin(seed)`` is called after each reset.  An
    episode ends on success, after ``max_steps`` steps, or when ``end`` says so (failed; the
    steps not taken cost nothing, as in the paper).  ``calls()``, if given, counts the task
    action's calls so far; the episodes record how many each made."""
    rewards, lengths, successes, made = [], [], 0, []
    episode: dict[str, int | None] = {"called": 0, "done_at": None}  # this episode's

    def start(seed: int) -> None:
        begin(seed)
        episode.update(called=calls() if calls is not None else 0, done_at=None)
        if end is not None:
            end.begin()

    def stop(n: int, before: Mapping[str, float], after: Mapping[str, float]) -> bool:
        if task_done(after):
            episode["done_at"] = n
            return True
        return end is not None and end(before, after)

    for episode_seed in episode_seeds:
        length = play_episode(world, int(episode_seed), start, policy, max_steps, stop)
        successes += episode["done_at"] is not None
        rewards.append(episode_reward(episode["done_at"], length))
        lengths.append(length)
        if calls is not None:
            made.append(calls() - (episode["called"] or 0))
    return Episodes(tuple(rewards), tuple(lengths), successes, tuple(made))


def evaluate_babbling(
    world,
    episodes: int = 100,
    max_steps: int = 300,
    seed: int = 0,
    params: Params = Params(),
    end: EndWhenMoved | None = None,
) -> Episodes:
    """The babbling baseline alone (§9)."""
    seeds, policy_seed = _seeds(seed, episodes)
    motors = [v.name for v in world.variables if v.kind == "motor"]
    babbler = Babbler(motors, params, policy_seed)
    return run_episodes(babbler, babbler.begin, world, seeds, max_steps, end)


def evaluate(
    agent,
    world,
    episodes: int = 100,
    max_steps: int = 300,
    seed: int = 0,
    baseline: Episodes | None = None,
    task: str = BANG_ACTION,
    end: EndWhenMoved | None = None,
) -> EvaluationResult:
    """Evaluate a frozen copy of ``agent`` on ``world`` beside the babbling baseline (§9).

    ``world`` must show ``bang`` (the evaluation world has every variable).  Where the agent
    has no ``task`` action its episodes *are* babbling, so the baseline is reported for both.
    ``end``: the paper's one-stroke episodes (:class:`EndWhenMoved`); None: an episode ends
    only on success or after ``max_steps``.  A ``baseline`` passed in must use the same.
    """
    seeds, policy_seed = _seeds(seed, episodes)
    if baseline is None:
        baseline = evaluate_babbling(world, episodes, max_steps, seed, agent.params, end)
    frozen = agent.frozen(seed=policy_seed, task=task)
    has_action = frozen.task is not None
    if has_action:
        name = frozen.action(task).name
        own = run_episodes(
            frozen.step,
            frozen.begin_episode,
            world,
            seeds,
            max_steps,
            end,
            lambda: frozen.counters.calls(name),
        )
    else:
        own = baseline
    return EvaluationResult(
        step=int(agent.t),
        episodes=episodes,
        mean_reward=own.mean,
        stderr=own.stderr,
        success_rate=own.success_rate,
        rewards=own.rewards,
        steps=own.steps,
        baseline_mean_reward=baseline.mean,
        baseline_stderr=baseline.stderr,
        baseline_success_rate=baseline.success_rate,
        baseline_rewards=baseline.rewards,
        has_task_action=has_action,
        seed=seed,
        episode_end=episode_end_name(end),
        task_calls=own.calls if has_action else (0,) * len(own.rewards),
    )


def _seeds(seed: int, episodes: int) -> tuple[list[int], int]:
    """Episode reset seeds and a policy seed, all from the evaluation's own seed."""
    rng = np.random.default_rng(seed)
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=episodes)]
    return seeds, int(rng.integers(0, 2**31 - 1))


@dataclass(frozen=True)
class ProbeResult:
    """A frozen copy calling one action again and again, beside a babbling copy, over the
    same episodes (``qlap probe``): per episode the step at which the action's goal event
    first happened (None: never), the calls of the action, and the labels ``watch`` gave."""

    action: str
    max_steps: int
    goal_steps: tuple[int | None, ...]
    calls: tuple[int, ...]
    labels: tuple[tuple[str, ...], ...]
    baseline_goal_steps: tuple[int | None, ...]
    baseline_labels: tuple[tuple[str, ...], ...]

    @property
    def episodes(self) -> int:
        return len(self.goal_steps)

    @staticmethod
    def reached(steps: Sequence[int | None]) -> int:
        """Episodes in which the goal event happened."""
        return sum(s is not None for s in steps)

    def to_dict(self) -> dict:
        """A JSON-ready dict."""
        data = asdict(self)
        for key, value in data.items():
            if isinstance(value, tuple):
                data[key] = [list(v) if isinstance(v, tuple) else v for v in value]
        return data


class _GoalOnset:
    """A frozen agent's policy that notes the first step (0-based, by the reading the agent
    sensed) at which ``goal`` starts to hold after not holding."""

    def __init__(self, frozen, goal) -> None:
        self.frozen, self.goal = frozen, goal
        self.n = 0
        """Steps of this episode so far."""
        self.held: bool | None = None
        """Whether the goal held at the previous step (None: no step yet)."""
        self.reached: int | None = None
        """The step at which the goal started to hold, once it has."""

    def begin(self) -> None:
        """A new episode."""
        self.n, self.held, self.reached = 0, None, None

    def step(self, reading: Mapping[str, float]) -> Mapping[str, float]:
        motors = self.frozen.step(reading)  # senses the reading of step n
        holds = self.frozen.model.holds(self.goal)
        if self.reached is None and holds and self.held is False:
            self.reached = self.n
        self.held = holds
        self.n += 1
        return motors


def probe(
    agent,
    world,
    action: str,
    episodes: int = 40,
    max_steps: int = 300,
    seed: int = 0,
    watch: Callable[[Mapping[str, float], Mapping[str, float]], Sequence[str]] | None = None,
) -> ProbeResult:
    """Let a frozen copy of ``agent`` call ``action`` (a name, ``qa(X, x)``) again and again
    in ``episodes`` episodes of at most ``max_steps`` steps, as the evaluation does with
    ``qa(bang, 1)`` (§9), and a babbling copy in the same episodes; record when the action's
    goal event ``X→x`` first happens in each.  ``watch(before, after)`` names what a step
    showed (the app's: the block moved, the block fell).  Raises ``KeyError`` naming the
    action if the agent has none of that name, ``ValueError`` for a motor action."""
    found = agent.action(action)
    if found is None:
        raise KeyError(action)
    if found.motor:
        raise ValueError(f"{action} is a motor action: it sets its value at once, no plan to probe")
    goal = found.goal
    seeds, policy_seed = _seeds(seed, episodes)

    def run(frozen) -> tuple[list[int | None], list[int], list[tuple[str, ...]]]:
        goal_steps: list[int | None] = []
        calls: list[int] = []
        labels: list[tuple[str, ...]] = []
        seen: set[str] = set()
        onset, called = _GoalOnset(frozen, goal), [0]

        def start(seed: int) -> None:
            frozen.begin_episode(seed)
            onset.begin()
            seen.clear()
            called[0] = frozen.counters.calls(found.name)

        def look(n: int, before: Mapping[str, float], after: Mapping[str, float]) -> bool:
            if watch is not None:
                seen.update(watch(before, after))
            return False

        for episode_seed in seeds:
            play_episode(world, int(episode_seed), start, onset.step, max_steps, look)
            goal_steps.append(onset.reached)
            calls.append(frozen.counters.calls(found.name) - called[0])
            labels.append(tuple(sorted(seen)))
        return goal_steps, calls, labels

    own = run(agent.frozen(seed=policy_seed, task=action))
    baseline = run(agent.frozen(seed=policy_seed, task=None))
    return ProbeResult(
        action=found.name,
        max_steps=max_steps,
        goal_steps=tuple(own[0]),
        calls=tuple(own[1]),
        labels=tuple(own[2]),
        baseline_goal_steps=tuple(baseline[0]),
        baseline_labels=tuple(baseline[2]),
    )
