"""A study in the SQLite log: the paper's experiment as a named group of runs (§9;
docs/design.md).

The ``studies`` table lives in the same database file as the runs (``app/db.py``); each of a
study's runs carries its ``study_id`` and ``condition``.  This module owns that table: create,
find, list, and record the study's status and the process that runs it.

| column | meaning |
|---|---|
| ``id`` | integer primary key |
| ``name`` | unique, chosen by the user or derived from the config |
| ``config`` | the :class:`StudyConfig` as JSON |
| ``status`` | ``created``, ``running``, ``finished``, ``interrupted``, ``failed`` |
| ``pid`` | the process running the study while ``running`` |
| ``error`` | why it failed |
| ``created``, ``finished`` | ISO timestamps (UTC) |
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import sqlite_utils

from app import db as log
from app.runs.loop import EPISODE_ENDS
from app.runs.processes import owner_alive, process_start
from qlap.actions import BANG_ACTION, hand_block_actions
from qlap.params import Params

STATUSES = ("created", "running", "finished", "interrupted", "failed")


Condition = Literal["transfer", "non-transfer"]
CONDITIONS: tuple[Condition, ...] = ("transfer", "non-transfer")
"""The paper's two conditions, in this fixed order (it decides the seed streams)."""
TASK_VARIABLES = ("bang", "z_f")
"""Hidden from the transfer condition during its first phase [paper]."""
BACKENDS = ("process", "ray")


class StudyError(ValueError):
    """A study that cannot be run as asked (bad config, name clash, missing backend)."""


@dataclass(frozen=True)
class StudyConfig:
    """What defines a study's numbers; how it is executed (workers, backend) is not part of it."""

    agents: int = 20
    """Agents per condition [paper: 20]."""
    steps: int = 150_000
    """Steps of each phase [paper: 150 000]; the transfer condition runs two phases."""
    conditions: tuple[str, ...] = CONDITIONS
    """Which of :data:`CONDITIONS` to run."""
    evaluate_every: int = 10_000
    """Steps between evaluations [paper: 10 000]; also the reporting interval of Figs. 4–6."""
    episodes: int = 100
    """Episodes per evaluation [paper: 100]."""
    seed: int = 0
    """The study's seed; every agent's seed is derived from it (:func:`agent_seed`)."""
    checkpoint_every: int = 10_000
    """Steps between agent checkpoints (what an interrupted study resumes from)."""
    params: Params = field(default_factory=Params)
    """QLAP's parameters, the same for every agent."""
    episode_end: str = "task"
    """When an evaluation episode ends (:attr:`app.runs.loop.RunConfig.episode_end`)."""

    def __post_init__(self) -> None:
        check_config(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        data = dataclasses.asdict(self)
        data["conditions"] = list(self.conditions)
        data["params"] = self.params.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudyConfig:
        """Rebuild from :meth:`to_dict`."""
        values = dict(data)
        values["conditions"] = tuple(values.get("conditions", CONDITIONS))
        values["params"] = Params.from_dict(values.get("params", {}))
        return cls(**values)

    def default_name(self) -> str:
        """A name that identifies the config's size and seed, e.g. ``study-6x150000-seed0``."""
        return f"study-{self.agents}x{self.steps}-seed{self.seed}"


def check_config(config: StudyConfig) -> None:
    """Raise :class:`StudyError` naming the first bad field."""
    unknown = [c for c in config.conditions if c not in CONDITIONS]
    if unknown or not config.conditions:
        raise StudyError(f"conditions must be among {', '.join(CONDITIONS)}, not {unknown}")
    for name in ("agents", "steps", "evaluate_every", "episodes", "checkpoint_every"):
        if getattr(config, name) < 1:
            raise StudyError(f"{name} must be at least 1, not {getattr(config, name)}")
    if config.episode_end not in EPISODE_ENDS:
        raise StudyError(
            f"episode_end must be one of {', '.join(EPISODE_ENDS)}, not {config.episode_end!r}"
        )
    if config.steps % config.evaluate_every:
        raise StudyError("steps must be a multiple of evaluate_every")


def agent_seed(study_seed: int, condition: str, index: int) -> int:
    """The seed of agent ``index`` of ``condition``: its own stream of the study's seed sequence."""
    key = (CONDITIONS.index(condition), index)
    return int(np.random.SeedSequence(study_seed, spawn_key=key).generate_state(1)[0])


def paired_evaluation_seed(study_seed: int, index: int) -> int:
    """The evaluation seed base of agent ``index`` in *both* conditions: the transfer and the
    non-transfer agent ``index`` are evaluated on the same episodes, so their babbling baselines
    are equal and Fig. 3 compares like with like."""
    key = (len(CONDITIONS), index)
    return int(np.random.SeedSequence(study_seed, spawn_key=key).generate_state(1)[0])


def phase_offset(config: StudyConfig, condition: str) -> int:
    """The step at which a condition's curves start: the transfer condition's second phase."""
    return config.steps if condition == "transfer" else 0


def run_config(config: StudyConfig, condition: str, index: int):
    """The :class:`app.runs.loop.RunConfig` of one agent (the paper's Section IV.C)."""
    from app.runs.loop import RunConfig

    common: dict[str, Any] = dict(
        seed=agent_seed(config.seed, condition, index),
        evaluate_every=config.evaluate_every,
        evaluation_episodes=config.episodes,
        checkpoint_every=config.checkpoint_every,
        params=config.params,
        reset_at_checkpoint=True,
        evaluation_seed_base=paired_evaluation_seed(config.seed, index),
        episode_end=config.episode_end,
    )
    if condition == "non-transfer":
        return RunConfig(steps=config.steps, hidden=(), **common)
    # Evaluating the first phase is pointless: the agent has no bang variable yet.
    return RunConfig(
        steps=2 * config.steps,
        hidden=TASK_VARIABLES,
        reveal_at=config.steps,
        evaluate_after=config.steps,
        **common,
    )


class StudyNotFound(LookupError):
    """No study with that id or name in the log."""


@dataclass(frozen=True)
class StudyRecord:
    """One row of the ``studies`` table."""

    id: int
    name: str
    config: dict
    status: str
    pid: int | None
    error: str | None
    created: str
    finished: str | None
    checkpoints: str | None = None
    """The checkpoint store its agents use (a folder or a URL); None: the settings' folder."""
    pid_started: str | None = None
    """The start time of the process ``pid`` names (app/runs/processes.py: pids are reused)."""

    def to_dict(self) -> dict:
        """JSON-ready (without the process's start time)."""
        return {k: v for k, v in self.__dict__.items() if k != "pid_started"}

    @property
    def process_alive(self) -> bool:
        """Whether the process recorded as running it still runs (the same process, not a
        later one given its pid)."""
        return owner_alive(self.pid, self.pid_started)


def now() -> str:
    """The current UTC time as ISO text."""
    return datetime.now(UTC).isoformat(timespec="seconds")


@contextmanager
def connect(db_path: str | Path) -> Iterator[sqlite_utils.Database]:
    """A connection to the log (:func:`app.db.connect`) with the ``studies`` table present."""
    db = log.connect(db_path)
    try:
        ensure_table(db)
        yield db
    finally:
        db.close()


def ensure_table(db: sqlite_utils.Database) -> None:
    """Create the ``studies`` table if it is missing (and add columns a newer version has)."""
    if "studies" in db.table_names():
        for column in ("checkpoints", "pid_started"):
            if column not in db["studies"].columns_dict:
                db.table("studies").add_column(column, str)
        return
    db.table("studies").create(
        {
            "id": int,
            "name": str,
            "config": str,
            "status": str,
            "pid": int,
            "error": str,
            "created": str,
            "finished": str,
            "checkpoints": str,
            "pid_started": str,
        },
        pk="id",
        not_null={"name", "config", "status", "created"},
        if_not_exists=True,
    )
    db.table("studies").create_index(["name"], unique=True, if_not_exists=True)


def create_study(db_path: str | Path, name: str, config: dict) -> StudyRecord:
    """Insert a new study (status ``created``) and return it."""
    with connect(db_path) as db:
        row = {
            "name": name,
            "config": json.dumps(config, sort_keys=True),
            "status": "created",
            "created": now(),
        }
        study_id = db.table("studies").insert(row).last_pk
        assert study_id is not None, "sqlite gave the new study no id"
        return _record(db.table("studies").get(study_id))


def find_study(db_path: str | Path, key: int | str) -> StudyRecord:
    """The study named ``key``, else with id ``key``; :class:`StudyNotFound` if there is none."""
    with connect(db_path) as db:
        rows = list(db["studies"].rows_where("name = ?", [str(key)]))
        if not rows and str(key).isdigit():
            rows = list(db["studies"].rows_where("id = ?", [int(key)]))
        if not rows:
            raise StudyNotFound(f"no study {key!r} in {db_path}")
        return _record(rows[0])


def list_studies(db_path: str | Path) -> list[StudyRecord]:
    """Every study, newest first."""
    with connect(db_path) as db:
        return [_record(r) for r in db["studies"].rows_where(order_by="id desc")]


def set_status(
    db_path: str | Path, study_id: int, status: str, error: str | None = None
) -> StudyRecord:
    """Record a study's status; ``running`` stores this process's pid, an end status the time."""
    assert status in STATUSES, status
    update: dict = {"status": status, "error": error}
    update["pid"] = os.getpid() if status == "running" else None
    update["pid_started"] = process_start() if status == "running" else None
    update["finished"] = now() if status in ("finished", "failed", "interrupted") else None
    with connect(db_path) as db:
        db.table("studies").update(study_id, update)
        return _record(db.table("studies").get(study_id))


def set_checkpoints(db_path: str | Path, study_id: int, root: str) -> StudyRecord:
    """Record the checkpoint store of a study (its first run chooses it)."""
    with connect(db_path) as db:
        db.table("studies").update(study_id, {"checkpoints": root})
        return _record(db.table("studies").get(study_id))


def _record(row: dict) -> StudyRecord:
    return StudyRecord(
        id=int(row["id"]),
        name=row["name"],
        config=json.loads(row["config"]),
        status=row["status"],
        pid=row.get("pid"),
        error=row.get("error"),
        created=row["created"],
        finished=row.get("finished"),
        checkpoints=row.get("checkpoints"),
        pid_started=row.get("pid_started"),
    )


# --- a study's curves, read from the log ------------------------------------------------------

SERIES = (
    "reward",
    "baseline",
    "success_rate",
    "bang_exploration",
    "bang_subaction",
    "hand_exploration",
    "hand_subaction",
    "dbns",
)
"""Per agent and evaluation point: Fig. 3 (``reward``, with the babbling ``baseline``), Fig. 4
(calls to ``qa(bang, true)`` in the interval), Fig. 5 (calls to the hand-relative-to-block
actions in the interval), Fig. 6 (``dbns``)."""


@dataclass(frozen=True)
class ConditionData:
    """One condition of a study: its agents (rows) at each evaluation point (columns).

    ``steps`` are counted from the start of the condition's evaluated phase: the transfer
    condition's points 150 000 + 10 000·k are reported as 10 000·k (§9).  NaN marks a
    point an agent has not reached.
    """

    condition: str
    offset: int
    steps: tuple[int, ...]
    runs: tuple[dict, ...]
    series: dict[str, np.ndarray]


def study_data(db_path: str | Path, record: StudyRecord) -> dict[str, ConditionData]:
    """Every condition of the study, in the config's order, read from the log."""

    config = StudyConfig.from_dict(record.config)
    every = config.evaluate_every
    grid = tuple(every * k for k in range(1, config.steps // every + 1))
    with connect(db_path) as db:
        return {
            c: _condition_data(db, record.id, c, phase_offset(config, c), grid)
            for c in config.conditions
        }


def _condition_data(db, study_id: int, condition: str, offset: int, grid) -> ConditionData:
    runs = sorted(
        db.query(
            "select id, name, status, step, config from runs where study_id = ? and condition = ?",
            [study_id, condition],
        ),
        key=lambda r: int(r["name"].rsplit("/", 1)[-1]),
    )
    rows = [_agent_series(db, run["id"], offset, grid) for run in runs]
    series = {
        name: np.array([r[name] for r in rows], dtype=float).reshape(len(rows), len(grid))
        for name in SERIES
    }
    described = tuple(
        {
            "id": r["id"],
            "index": int(r["name"].rsplit("/", 1)[-1]),
            "name": r["name"],
            "status": r["status"],
            "step": r["step"],
            "seed": json.loads(r["config"]).get("seed"),
        }
        for r in runs
    )
    return ConditionData(condition, offset, grid, described, series)


def _agent_series(db, run_id: int, offset: int, grid) -> dict[str, list[float]]:
    evaluations = {
        r["step"]: r
        for r in db.query(
            "select step, mean_reward, baseline_mean_reward, success_rate from evaluations "
            "where run_id = ?",
            [run_id],
        )
    }
    boundaries = [offset + s for s in grid]
    marks = ",".join("?" * (len(boundaries) + 1))
    metrics = {
        r["step"]: r
        for r in db.query(
            f"select step, dbns, calls_total from metrics where run_id = ? and step in ({marks})",
            [run_id, offset, *boundaries],
        )
    }
    out: dict[str, list[float]] = {name: [] for name in SERIES}
    previous = _calls(metrics.get(offset)) if offset else _NO_CALLS
    for boundary in boundaries:
        evaluation = evaluations.get(boundary, {})
        out["reward"].append(_number(evaluation.get("mean_reward")))
        out["baseline"].append(_number(evaluation.get("baseline_mean_reward")))
        out["success_rate"].append(_number(evaluation.get("success_rate")))
        row = metrics.get(boundary)
        now_calls = _calls(row)
        for name, value in _interval_calls(previous, now_calls).items():
            out[name].append(value)
        out["dbns"].append(_number(row["dbns"]) if row else math.nan)
        previous = now_calls
    return out


_NO_CALLS: dict[str, float] = {
    "bang_exploration": 0.0,
    "bang_subaction": 0.0,
    "hand_exploration": 0.0,
    "hand_subaction": 0.0,
}


def _calls(row: dict | None) -> dict[str, float] | None:
    """Cumulative calls at a metrics row: ``qa(bang, true)`` and the hand-block actions."""
    if row is None:
        return None
    totals = json.loads(row["calls_total"] or "{}")
    bang = totals.get(BANG_ACTION, {})
    hand = [totals[name] for name in hand_block_actions(totals)]
    return {
        "bang_exploration": float(bang.get("exploration", 0)),
        "bang_subaction": float(bang.get("subaction", 0)),
        "hand_exploration": float(sum(c.get("exploration", 0) for c in hand)),
        "hand_subaction": float(sum(c.get("subaction", 0) for c in hand)),
    }


def _interval_calls(before: dict | None, after: dict | None) -> dict[str, float]:
    if before is None or after is None:
        return {name: math.nan for name in _NO_CALLS}
    return {name: after[name] - before[name] for name in _NO_CALLS}


def _number(value) -> float:
    return math.nan if value is None else float(value)
