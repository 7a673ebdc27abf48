"""Pydantic models of the REST API: what a client may send and what it gets back."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from app.runs.loop import EpisodeEnd
from qlap.params import ActionChoice
from sim.variables import SENSOR_NAMES

MAX_STEPS = 100_000_000


def _no_bool_or_text(value: Any) -> Any:
    if isinstance(value, bool | str | bytes):
        raise PydanticCustomError("int_type", "Input should be a valid integer")
    return value


Int = Annotated[int, BeforeValidator(_no_bool_or_text)]
"""An integer (or a float with no fraction, as JSON Schema's ``integer`` allows), never a
boolean or a string of digits."""


def checked_params(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` unchanged if they make a valid :class:`qlap.params.Params` (names, types,
    choices and each field's range, all from ``Params`` itself); ``ValueError`` naming the
    field, the value and the range otherwise (a 422)."""
    from qlap.params import Params

    Params().with_overrides(params)
    return params


class RunCreate(BaseModel):
    """A new run's config; every field is optional (§8–9 give the defaults)."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = Field(None, max_length=200, description="a label for the run list")
    seed: Int = Field(0, ge=0, le=2**32 - 1, description="seed of the world and the agent")
    steps: Int = Field(150_000, gt=0, le=MAX_STEPS, description="the run's step budget")
    hidden: list[str] = Field(
        default_factory=list,
        max_length=len(SENSOR_NAMES) * 2,
        description=f"variables hidden from the agent, of {SENSOR_NAMES}",
    )
    reveal_at: Int | None = Field(
        None, gt=0, le=MAX_STEPS, description="step at which hidden ones appear (≤ steps)"
    )
    action_choice: ActionChoice | None = Field(
        None, description="exploration choice, a shorthand for params.action_choice (random)"
    )
    evaluate_every: Int | None = Field(
        10_000, gt=0, le=MAX_STEPS, description="steps between evaluations; null for none"
    )
    evaluation_episodes: Int = Field(100, gt=0, le=10_000, description="episodes per evaluation")
    episode_end: EpisodeEnd = Field(
        "task",
        description="evaluation episodes end on success or after 300 steps (task), or "
        "also once the block was moved and came to rest (moved: the paper's one stroke)",
    )
    pace: float | None = Field(
        None,
        gt=0,
        le=1_000_000,
        description="most steps per second while it runs (20: the paper's real time); "
        "null: as fast as it goes; changeable with POST /api/runs/{id}/pace",
    )
    params: dict[str, Any] = Field(
        default_factory=dict,
        max_length=200,
        description="QLAP parameters to change (qlap.params.Params fields), e.g. "
        '{"min_pair_lift": 2, "action_choice": "iac"}; each number within its field\'s '
        "range (docs/parameters.md)",
    )

    @field_validator("params")
    @classmethod
    def _known_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        return checked_params(params)

    @model_validator(mode="after")
    def _reveal_within_steps(self) -> RunCreate:
        if self.reveal_at is not None and self.reveal_at > self.steps:
            raise ValueError(
                f"reveal_at ({self.reveal_at}) must not be beyond steps ({self.steps})"
            )
        return self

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
    viser_port: int | None = Field(None, description="unused (logs of earlier versions)")
    view_url: str = Field(description="the run's 3D view: viser's client on this server")
    step: int = 0
    steps: int | None = None
    error: str | None = None
    checkpoint: str | None = None
    pace: float | None = Field(None, description="most steps per second; null: unlimited")


class PaceChange(BaseModel):
    """A going run's new cap on steps per second."""

    model_config = ConfigDict(extra="forbid")

    pace: float | None = Field(
        ..., ge=0, le=1_000_000, description="steps per second (20: real time); null or 0: none"
    )


class Scene(BaseModel):
    """Steps of a run's recorded scene, as columns (app/runs/record.py)."""

    run_id: int
    start: int
    first: int | None = Field(None, description="the run's first recorded step")
    last: int | None = Field(None, description="the run's last recorded step (so far)")
    steps: list[int]
    hand_x: list[float]
    hand_y: list[float]
    x: list[float]
    y: list[float]
    z: list[float]
    qx: list[float]
    qy: list[float]
    qz: list[float]
    qw: list[float]
    length: list[float] = Field(description="the block's length along x")
    flags: list[int] = Field(description="1: bang (block on the floor); 2: a new block")
    focus: list[list[Any]] = Field(
        description="[step, exploration action, plan stack] at the first step and each change"
    )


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
    """One evaluation of a frozen copy of the agent (§9)."""

    run_id: int
    step: int
    mean_reward: float | None = None
    stderr: float | None = None
    success_rate: float | None = None
    baseline_mean_reward: float | None = None
    baseline_stderr: float | None = None
    episodes: int | None = None
    called_episodes: int | None = Field(
        None, description="episodes in which qa(bang, 1) was called (null in old logs)"
    )
    paired_difference: float | None = Field(
        None, description="mean over episodes of own minus babbling reward in the same episode"
    )
    paired_stderr: float | None = Field(None, description="its standard error")


class LandmarkChange(BaseModel):
    """A landmark added to (or removed from) a variable's quantity space (§5)."""

    id: int
    run_id: int
    step: int
    variable: str
    value: float
    change: str


class ActionChange(BaseModel):
    """An action's move between open, full, closed and deleted (§6)."""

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


class Ladder(BaseModel):
    """The chain to qa(bang, 1) link by link, from the run's latest checkpoint (``qlap ladder``):
    each link's world truth (the agent's raw history), the agent's best DBN, plan and action."""

    checkpoint: str
    step: int
    dbns: int
    plans: int
    landmarks: int
    history_steps: int
    experience: dict[str, Any] | None
    links: list[dict[str, Any]]
    first_broken: str | None
    task: dict[str, Any]


class Variables(BaseModel):
    """The world's variables that a run may hide."""

    hideable: list[str]


class ErrorBody(BaseModel):
    """Every error's body: a message naming what was wrong."""

    detail: Any
