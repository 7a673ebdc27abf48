"""Pydantic models of the REST API: what a client may send and what it gets back."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from sim.variables import SENSOR_NAMES

MAX_STEPS = 100_000_000


class RunCreate(BaseModel):
    """A new run's config; every field is optional (QLAP.md §8–9 give the defaults)."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = Field(None, max_length=200, description="a label for the run list")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="seed of the world and the agent")
    steps: int = Field(150_000, gt=0, le=MAX_STEPS, description="the run's step budget")
    hidden: list[str] = Field(
        default_factory=list, description=f"variables hidden from the agent, of {SENSOR_NAMES}"
    )
    reveal_at: int | None = Field(None, gt=0, description="step at which hidden ones appear")
    action_choice: Literal["random", "iac"] | None = Field(
        None, description="exploration choice (default: params.action_choice, random)")
    evaluate_every: int | None = Field(
        10_000, gt=0, description="steps between evaluations; null for none"
    )
    evaluation_episodes: int = Field(100, gt=0, le=10_000, description="episodes per evaluation")
    episode_end: Literal["task", "moved"] = Field(
        "task", description="evaluation episodes end on success or after 300 steps (task), or "
        "also once the block was moved and came to rest (moved: the paper's one stroke)")
    params: dict[str, Any] = Field(
        default_factory=dict,
        description="QLAP parameters to change (qlap.params.Params fields), e.g. "
        '{"replay_history": true, "plan_choice": "state"}',
    )

    @field_validator("params")
    @classmethod
    def _known_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        from qlap.params import Params

        Params().with_overrides(params)  # ValueError naming the field: a 422
        return params

    @field_validator("hidden")
    @classmethod
    def _known_variables(cls, hidden: list[str]) -> list[str]:
        unknown = [name for name in hidden if name not in SENSOR_NAMES]
        if unknown:
            raise ValueError(
                f"unknown variable(s) {', '.join(unknown)}; hideable: {', '.join(SENSOR_NAMES)}"
            )
        return list(dict.fromkeys(hidden))


class Run(BaseModel):
    """A run as the log holds it."""

    id: int
    name: str | None = None
    status: str
    config: dict[str, Any]
    study_id: int | None = None
    condition: str | None = None
    created_at: float
    started_at: float | None = None
    finished_at: float | None = None
    pid: int | None = None
    viser_port: int | None = None
    viser_url: str | None = Field(None, description="the run's live 3D view, while it runs")
    step: int = 0
    steps: int | None = None
    error: str | None = None
    checkpoint: str | None = None


class Metric(BaseModel):
    """One row of a run's development, logged every ``log_every`` steps."""

    run_id: int
    step: int
    wall_time: float
    dbns: int
    plans: int
    actions_open: int
    actions_full: int
    actions_closed: int
    landmarks_total: int
    landmarks: dict[str, list[float]]
    calls: dict[str, dict[str, int]]
    calls_total: dict[str, dict[str, int]]
    bang_action: int | None = None
    bang_calls: int | None = None
    bang_calls_total: int | None = None
    exploration_action: str | None = None
    plan_stack: list[str] = []
    steps_per_second: float | None = None
    blocks_replaced: int | None = None
    falls: int | None = None
    """Blocks that fell to the floor so far (the world's life)."""
    block_moved_steps: int | None = None
    """Steps so far on which the block moved (how much the hand plays with it)."""


class Evaluation(BaseModel):
    """One evaluation of a frozen copy of the agent (QLAP.md §9)."""

    run_id: int
    step: int
    mean_reward: float | None = None
    stderr: float | None = None
    success_rate: float | None = None
    baseline_mean_reward: float | None = None
    baseline_stderr: float | None = None
    episodes: int | None = None
    called_episodes: int | None = Field(
        None, description="episodes in which qa(bang, 1) was called (null before session 8)")
    paired_difference: float | None = Field(
        None, description="mean over episodes of own minus babbling reward in the same episode")
    paired_stderr: float | None = Field(None, description="its standard error")


class LandmarkChange(BaseModel):
    """A landmark added to (or removed from) a variable's quantity space (QLAP.md §5)."""

    id: int
    run_id: int
    step: int
    variable: str
    value: float
    change: str


class ActionChange(BaseModel):
    """An action's move between open, full, closed and deleted (QLAP.md §6)."""

    id: int
    run_id: int
    step: int
    action: str
    status: str
    previous: str | None = None


class Landmarks(BaseModel):
    """The landmarks a run has learned, by variable, and how they came."""

    step: int | None = None
    landmarks: dict[str, list[float]]
    changes: list[LandmarkChange]


class Actions(BaseModel):
    """The actions a run has learned (status, success rate, plans) and their status changes."""

    step: int | None = None
    actions: list[dict[str, Any]]
    changes: list[ActionChange]


class Dbns(BaseModel):
    """The DBNs a run holds now."""

    step: int | None = None
    dbns: list[dict[str, Any]]


class Pairs(BaseModel):
    """Why a DBN has not formed: pairs of the run's latest checkpoint judged by §3's rules."""

    checkpoint: str
    step: int
    rules: dict[str, int | float]
    pairs_found: int
    pairs: list[dict[str, Any]]


class Variables(BaseModel):
    """The world's variables that a run may hide."""

    hideable: list[str]


class ErrorBody(BaseModel):
    """Every error's body: a message naming what was wrong."""

    detail: Any
