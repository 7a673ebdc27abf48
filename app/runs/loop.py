"""One run: a world, an agent, evaluations, checkpoints, the transfer reveal (docs/design.md).

Used by ``qlap run``, by the dashboard's worker processes and by the experiment runner.  A
:class:`RunLoop` owns a training world (``sim.World`` with the config's hidden variables), the
:class:`qlap.agent.Agent`, and, from its first evaluation on, a separate evaluation world with
every variable and its own seed (§9).

- Evaluation every ``evaluate_every`` steps on the evaluation world; every evaluation of a run
  uses the same episode starts (the evaluation seed is fixed per run), so the babbling baseline
  is computed once and reused.
- A checkpoint every ``checkpoint_every`` steps into ``checkpoint_dir``: ``step-<t>.json`` +
  ``step-<t>.npz`` (the agent) and ``runloop.json`` (the loop: step, evaluations, baseline).
- ``reveal_at``: after step ``reveal_at`` the hidden variables become visible (the transfer
  condition's second phase); the agent meets them in the next reading.
- ``resume=True`` loads the latest checkpoint.  The agent continues exactly; the physics cannot
  be restored, so the training world restarts from a reset seeded from ``(seed, step)``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from qlap.agent import Agent
from qlap.checkpoint import latest_checkpoint
from qlap.evaluation import EndWhenMoved, Episodes, EvaluationResult, evaluate
from qlap.params import Params

EpisodeEnd = Literal["task", "moved"]
"""When an evaluation episode ends besides on success and after its steps (:class:`RunConfig`)."""
EPISODE_ENDS: tuple[str, ...] = typing.get_args(EpisodeEnd)
LOOP_STATE = "runloop.json"


class RunConfigError(ValueError):
    """A run configuration that cannot be run (bad steps, unknown action choice, ...)."""


@dataclass(frozen=True)
class RunConfig:
    """Everything one run is configured by (docs/design.md)."""

    seed: int = 0
    """Seeds the training world, the agent and (derived) the evaluation."""
    steps: int = 150_000
    """Agent steps to run."""
    hidden: tuple[str, ...] = ()
    """World variables hidden from the agent at the start (transfer: ``("bang", "z_f")``)."""
    reveal_at: int | None = None
    """Step after which the hidden variables are revealed; None keeps them hidden."""
    evaluate_every: int | None = 10_000
    """Steps between evaluations; None or 0 for none."""
    evaluation_episodes: int = 100
    """Episodes per evaluation [paper]."""
    checkpoint_every: int | None = 10_000
    """Steps between checkpoints (with a checkpoint_dir); None or 0 for none."""
    params: Params = field(default_factory=Params)
    """QLAP's parameters, the agent's own settings (``action_choice`` among them)."""
    episode_steps: int = 300
    """Longest evaluation episode [paper]."""
    evaluate_after: int = 0
    """Evaluations happen only after this step (the transfer condition skips its first phase)."""
    reset_at_checkpoint: bool = False
    """Reset the world at each checkpoint as a resume does, so a resumed run continues exactly
    as the uninterrupted one (the experiment's agents)."""
    episode_end: EpisodeEnd = "task"
    """When an evaluation episode ends besides on success and after ``episode_steps``:
    ``"moved"``, once the block has been moved and come to rest on the table (the paper's "or
    until the block was moved": one stroke per episode); ``"task"``, never (§9)."""
    evaluation_seed_base: int | None = None
    """When set, the evaluation's seed (its episodes and babbling baseline) derives from this
    instead of the run's seed: a study gives agent i of both conditions the same one, so their
    evaluations are paired."""

    def validate(self) -> None:
        """Raise :class:`RunConfigError` naming the first bad field."""
        if self.steps < 0:
            raise RunConfigError(f"steps must be at least 0, not {self.steps}")
        if self.reveal_at is not None and self.reveal_at < 0:
            raise RunConfigError(f"reveal_at must be at least 0, not {self.reveal_at}")
        for name in ("evaluate_every", "checkpoint_every"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise RunConfigError(f"{name} must be positive, not {value}")
        if self.evaluation_episodes < 1 or self.episode_steps < 1:
            raise RunConfigError("evaluation_episodes and episode_steps must be at least 1")
        if self.episode_end not in EPISODE_ENDS:
            raise RunConfigError(
                f"episode_end must be one of {', '.join(EPISODE_ENDS)}, not {self.episode_end!r}"
            )

    @property
    def evaluation_seed(self) -> int:
        """The evaluation's own seed, derived from the run's seed (or ``evaluation_seed_base``)."""
        base = self.seed if self.evaluation_seed_base is None else self.evaluation_seed_base
        return int(np.random.SeedSequence([base, 9]).generate_state(1)[0])

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        data["hidden"] = list(self.hidden)
        data["params"] = self.params.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunConfig:
        values = dict(data)
        # configs logged before the agent's settings lived in ``params`` only
        legacy_choice = values.pop("action_choice", None)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise RunConfigError(f"unknown run setting(s): {', '.join(unknown)}")
        if "hidden" in values:
            values["hidden"] = tuple(values["hidden"])
        if isinstance(values.get("params"), Mapping):
            values["params"] = Params.from_dict(dict(values["params"]))
        if legacy_choice is not None:
            base = values.get("params", Params())
            values["params"] = dataclasses.replace(base, action_choice=legacy_choice)
        return cls(**values)


def episode_end(name: str):
    """The evaluation's episode-end rule named ``name`` (:attr:`RunConfig.episode_end`)."""
    if name == "task":
        return None
    from sim.variables import BLOCK_MOVED, BLOCK_READINGS

    return EndWhenMoved(BLOCK_READINGS, BLOCK_MOVED)


def _sim_world(seed: int | None, hidden: Sequence[str]):
    from sim import World

    return World(seed=seed, hidden=tuple(hidden))


class RunLoop:
    """One agent in one world for ``config.steps`` steps (docs/design.md)."""

    def __init__(
        self,
        config: RunConfig,
        checkpoint_dir: Path | None = None,
        resume: bool = False,
        world_factory: Callable[..., Any] | None = None,
    ):
        config.validate()
        self.config = config
        self.checkpoint_dir = None if checkpoint_dir is None else Path(checkpoint_dir)
        self._make_world = world_factory or _sim_world
        self.world = self._make_world(seed=config.seed, hidden=config.hidden)
        self.evaluation_world = None
        self.evaluations: list[dict] = []
        self.baseline: Episodes | None = None
        self.evaluation_seconds = 0.0
        self._callbacks: dict[str, Callable | None] = {}
        self.agent = self._start_agent(resume)
        self._clock = (self.t, time.perf_counter(), 0.0)

    @property
    def t(self) -> int:
        return self.agent.t

    def _start_agent(self, resume: bool) -> Agent:
        latest = None
        if resume and self.checkpoint_dir is not None:
            latest = latest_checkpoint(self.checkpoint_dir)
        if latest is None:
            self.reading = self.world.reset(seed=self.config.seed)
            return Agent(self.world.variables, self.config.params, seed=self.config.seed)
        agent = Agent.load(latest)
        self._load_loop_state(agent.t)
        if self.config.reveal_at is not None and agent.t >= self.config.reveal_at:
            self.world.reveal(self.config.hidden)
        self.reading = self.world.reset(seed=self._restart_seed(agent.t))
        return agent

    def _restart_seed(self, t: int) -> int:
        return int(np.random.SeedSequence([self.config.seed, t]).generate_state(1)[0])

    # --- stepping ----------------------------------------------------------------------------

    def step(self) -> None:
        """One agent step; evaluates, checkpoints and reveals when due."""
        motors = self.agent.step(self.reading)
        t = self.agent.t
        if self.config.reveal_at is not None and t == self.config.reveal_at:
            self._reveal()
        self.reading = self.world.step(motors)
        if self.config.reveal_at is not None and t == self.config.reveal_at:
            self.agent.reveal(self.world.variables)
        if (
            self.config.evaluate_every
            and t % self.config.evaluate_every == 0
            and t > self.config.evaluate_after
        ):
            self.evaluate()
        if self.config.checkpoint_every and t % self.config.checkpoint_every == 0:
            self.checkpoint()

    def _reveal(self) -> None:
        if self.config.hidden:
            self.world.reveal(self.config.hidden)

    def run(
        self,
        should_stop: Callable[[], bool] = lambda: False,
        on_progress: Callable[[dict], None] | None = None,
        progress_every: int = 1000,
        on_evaluation: Callable[[int, EvaluationResult], None] | None = None,
        on_checkpoint: Callable[[Path], None] | None = None,
    ) -> None:
        """Step until ``config.steps`` or ``should_stop()``.

        ``on_progress(snapshot)`` every ``progress_every`` steps; ``on_evaluation(step, result)``
        after each evaluation; ``on_checkpoint(path)`` after each checkpoint.
        """
        self._callbacks = {"evaluation": on_evaluation, "checkpoint": on_checkpoint}
        try:
            while self.t < self.config.steps and not should_stop():
                self.step()
                if on_progress is not None and self.t % progress_every == 0:
                    on_progress(self.snapshot())
        finally:
            self._callbacks = {}

    # --- evaluation and checkpoints ------------------------------------------------------

    def evaluate(self) -> EvaluationResult:
        """Evaluate a frozen copy of the agent now (§9) on the evaluation world."""
        started = time.perf_counter()
        if self.evaluation_world is None:
            self.evaluation_world = self._make_world(seed=self.config.evaluation_seed, hidden=())
        result = evaluate(
            self.agent,
            self.evaluation_world,
            episodes=self.config.evaluation_episodes,
            max_steps=self.config.episode_steps,
            seed=self.config.evaluation_seed,
            baseline=self.baseline,
            end=episode_end(self.config.episode_end),
        )
        self.baseline = result.baseline
        self.evaluations.append(result.to_dict())
        self.evaluation_seconds += time.perf_counter() - started
        callback = self._callbacks.get("evaluation")
        if callback is not None:
            callback(result.step, result)
        return result

    def checkpoint(self) -> Path | None:
        """Save the agent and the loop's state; the agent's path, or None without a folder."""
        if self.checkpoint_dir is None:
            return None
        path = self.checkpoint_dir / f"step-{self.t}"
        self.agent.save(path)
        self._save_loop_state()
        if self.config.reset_at_checkpoint:
            self.reading = self.world.reset(seed=self._restart_seed(self.t))
        callback = self._callbacks.get("checkpoint")
        if callback is not None:
            callback(path)
        return path

    def _save_loop_state(self) -> None:
        assert self.checkpoint_dir is not None
        data = {
            "t": self.t,
            "config": self.config.to_dict(),
            "evaluations": self.evaluations,
            "baseline": None
            if self.baseline is None
            else {
                "rewards": list(self.baseline.rewards),
                "steps": list(self.baseline.steps),
                "successes": self.baseline.successes,
            },
        }
        target = self.checkpoint_dir / LOOP_STATE
        temporary = target.with_name(LOOP_STATE + ".tmp")
        temporary.write_text(json.dumps(data, allow_nan=False), encoding="utf-8")
        os.replace(temporary, target)

    def _load_loop_state(self, t: int) -> None:
        assert self.checkpoint_dir is not None
        path = self.checkpoint_dir / LOOP_STATE
        if not path.exists():
            return
        data = json.loads(path.read_text(encoding="utf-8"))
        self.evaluations = [e for e in data.get("evaluations", []) if e["step"] <= t]
        baseline = data.get("baseline")
        if baseline is not None:
            self.baseline = Episodes(
                tuple(baseline["rewards"]), tuple(baseline["steps"]), int(baseline["successes"])
            )

    # --- reporting ---------------------------------------------------------------------------

    def snapshot(self) -> dict:
        """``agent.snapshot()`` + world counters + steps per second since the last snapshot.

        Steps per second leave out the time spent in evaluations.
        """
        data = self.agent.snapshot()
        t0, wall0, evaluation0 = self._clock
        now = time.perf_counter()
        elapsed = (now - wall0) - (self.evaluation_seconds - evaluation0)
        data["steps_per_second"] = (self.t - t0) / elapsed if elapsed > 0 and self.t > t0 else None
        self._clock = (self.t, now, self.evaluation_seconds)
        data["blocks_replaced"] = int(getattr(self.world, "blocks_replaced", 0))
        data["replacement_reasons"] = dict(getattr(self.world, "replacement_reasons", {}))
        data["block_moved_steps"] = int(getattr(self.world, "block_moved_steps", 0))
        data["hidden"] = list(getattr(self.world, "hidden", ()))
        data["evaluations"] = len(self.evaluations)
        last = self.evaluations[-1] if self.evaluations else None
        data["last_evaluation"] = None if last is None else short_evaluation(last)
        return data

    def close(self) -> None:
        """Close both worlds; safe twice."""
        for world in (self.world, self.evaluation_world):
            if world is not None:
                world.close()

    def __enter__(self) -> RunLoop:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def short_evaluation(evaluation: Mapping[str, Any]) -> dict:
    """An evaluation's headline numbers (the snapshot's ``last_evaluation``, ``qlap run``)."""
    keys = (
        "step",
        "mean_reward",
        "stderr",
        "success_rate",
        "baseline_mean_reward",
        "baseline_stderr",
        "has_task_action",
    )
    return {k: evaluation[k] for k in keys}
