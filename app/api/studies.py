"""``/api/studies``: start, list, show, stop and export the paper's experiment (docs/design.md; §9).

A study runs in its own process (``qlap experiment --resume ID``), detached from the server: it
is a batch job of hours that checkpoints as it goes, so it outlives a server restart and is
stopped (``POST /api/studies/{id}/stop``: its agents checkpoint and leave) or resumed
(``POST /api/studies/{id}/resume``) explicitly.  Its runs are ordinary runs of the log with the
study's id, so ``/api/runs?study_id=ID`` lists them.  Its ``workers`` count against the
server's process budget (``QLAP_MAX_RUNS``, shared with the runs): one that does not fit is 429.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Query, status
from fastapi import Path as FastPath
from fastapi.responses import PlainTextResponse
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from app.api.deps import error_responses, get_manager, get_settings
from app.api.models import MAX_STEPS, Int, checked_params
from app.runs.loop import EpisodeEnd
from app.runs.manager import RunLimitReached, RunManager
from app.runs.memory import MemoryBudgetExceeded, check_budget
from app.settings import Settings
from app.studies import experiment, report, study
from app.studies.study import Condition
from qlap.params import Params

router = APIRouter(prefix="/api", tags=["studies"], responses=error_responses())
SettingsDep = Annotated[Settings, Depends(get_settings)]
Manager = Annotated[RunManager, Depends(get_manager)]


MAX_AGENTS = 1000
"""Most agents per condition a study may have."""
MAX_WORKERS = 256
"""Most agents a study may run at once (the process budget, ``QLAP_MAX_RUNS``, is the limit that
counts: a study whose workers do not fit is 429)."""


class StudyCreate(BaseModel):
    """A study to start; every field has the paper's default."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = Field(
        None, min_length=1, max_length=200, description="unique; default from the size and seed"
    )
    agents: Int = Field(20, ge=1, le=MAX_AGENTS, description="agents per condition")
    steps: Int = Field(150_000, ge=1, le=MAX_STEPS, description="steps per phase")
    conditions: list[Condition] = Field(
        default_factory=lambda: list(experiment.CONDITIONS), min_length=1, max_length=2
    )
    evaluate_every: Int = Field(10_000, ge=1, le=MAX_STEPS)
    episodes: Int = Field(100, ge=1, le=10_000)
    episode_end: EpisodeEnd = Field(
        "task", description="when an evaluation episode ends (moved: the paper's one stroke)"
    )
    seed: Int = Field(0, ge=0, le=2**32 - 1)
    checkpoint_every: Int = Field(10_000, ge=1, le=MAX_STEPS)
    workers: Int = Field(
        os.cpu_count() or 1,
        ge=1,
        le=MAX_WORKERS,
        description="agents run at once (counted in QLAP_MAX_RUNS)",
    )
    backend: Literal["process", "ray"] = Field(
        "process", description="local worker processes, or a Ray cluster (ray_address)"
    )
    ray_address: str | None = Field(
        None,
        min_length=1,
        max_length=300,
        pattern=r"^(auto|(ray://)?[A-Za-z0-9_.\-\[\]:]+:[0-9]{1,5})$",
        description="the cluster to join, e.g. 10.0.0.5:6379 or ray://head:10001 (default: a "
        "local Ray)",
    )
    checkpoints: str | None = Field(
        None,
        min_length=1,
        max_length=1000,
        pattern=r"^(/[^/\x00-\x1f]|(s3|gs|gcs|az|abfs|abfss)://)[^\x00-\x1f]*$",
        description="the agents' checkpoint store: an absolute folder under the server's data "
        "folder (QLAP_DATA; made if missing), or an s3://, gs:// or az:// URL (default: the "
        "server's checkpoint folder)",
    )

    params: dict[str, Any] = Field(
        default_factory=dict,
        max_length=200,
        description="QLAP parameters of every agent (qlap.params.Params fields), e.g. "
        '{"rest_ends_wait": false}; each number within its field\'s range (docs/parameters.md)',
    )
    keep_checkpoints: Int = Field(
        1,
        ge=0,
        le=1_000_000,
        description="agent checkpoints kept per run (1: the newest, all a resume needs; 0: all)",
    )

    @field_validator("params")
    @classmethod
    def _known_params(cls, params: dict[str, Any]) -> dict[str, Any]:
        return checked_params(params)

    @model_validator(mode="after")
    def _how_it_runs(self) -> StudyCreate:
        if self.backend == "ray" and self.ray_address is None:
            raise ValueError("backend ray needs the ray_address of a cluster to join")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError("ray_address needs backend ray")
        return self


class Study(BaseModel):
    """A study as the API shows it: its row, whether its process lives, its runs' progress."""

    id: int
    name: str
    config: dict[str, Any]
    status: str
    pid: int | None
    error: str | None
    created: str
    finished: str | None
    checkpoints: str | None = None
    """The checkpoint store its agents use (None: the server's checkpoint folder)."""
    alive: bool
    progress: dict[str, dict[str, int]]


def _study(settings: Settings, key: str) -> study.StudyRecord:
    """The study named ``key``, else with the id ``key``; 404 naming the key (never the
    server's paths) otherwise, also for digits that are no id (³, ٣, or past SQLite's range)."""
    try:
        return study.find_study(settings.db_path, key)
    except (study.StudyNotFound, ValueError, OverflowError):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"study {key!r} not found") from None


StudyKey = Annotated[str, FastPath(max_length=200, description="the study's id or name")]


def _model(settings: Settings, record: study.StudyRecord) -> Study:
    alive = record.status == "running" and record.process_alive
    fields = record.to_dict()
    if record.status == "running" and not alive:
        fields["status"] = "interrupted"  # its process died without saying so (kill -9)
    return Study(**fields, alive=alive, progress=_progress(settings, record.id))


def _progress(settings: Settings, study_id: int) -> dict[str, dict[str, int]]:
    with study.connect(settings.db_path) as db:
        rows = db.query(
            "select condition, count(*) as runs, sum(status = 'finished') as finished, "
            "coalesce(sum(step), 0) as steps from runs where study_id = ? group by condition",
            [study_id],
        )
        return {
            r["condition"]: {k: int(r[k] or 0) for k in ("runs", "finished", "steps")} for r in rows
        }


@router.post("/studies", status_code=status.HTTP_201_CREATED, response_model=Study)
def create_study(body: StudyCreate, settings: SettingsDep, manager: Manager) -> Study:
    """Create a study and start its process; 422 for a config that cannot run, 409 for a
    name taken by another config, 429 (and nothing created) when its workers do not fit the
    process budget (``QLAP_MAX_RUNS``, shared with the runs)."""
    # on a cluster the agents run on its nodes: here only the driver counts
    local = body.workers if body.backend == "process" else 1
    if local + manager.budget_used() > settings.max_runs:
        raise RunLimitReached(settings.max_runs, manager.budget_used(), local, True)
    if body.checkpoints and "://" not in body.checkpoints:
        _local_store(settings, body.checkpoints)
    try:
        config = experiment.StudyConfig(
            agents=body.agents,
            steps=body.steps,
            conditions=tuple(body.conditions),
            evaluate_every=body.evaluate_every,
            episodes=body.episodes,
            seed=body.seed,
            checkpoint_every=body.checkpoint_every,
            params=Params().with_overrides(body.params),
            episode_end=body.episode_end,
        )
    except experiment.StudyError as error:
        raise HTTPException(422, str(error)) from None
    for condition in config.conditions:  # each agent must fit a run's memory budget
        try:
            check_budget(study.run_config(config, condition, 0), settings.memory_budget)
        except MemoryBudgetExceeded as error:
            raise HTTPException(422, str(error)) from None
    try:
        record = experiment.open_study(settings.db_path, config, body.name)
    except experiment.StudyError as error:
        raise HTTPException(status.HTTP_409_CONFLICT, str(error)) from None
    options = _execution(body)
    manager.start_study(
        record.id, local, lambda: start_process(settings, record.id, body.workers, options)
    )
    return _model(settings, record)


LOCAL_STORE = (
    "checkpoints: a folder for the agents' checkpoints must lie under the server's data folder "
    "(QLAP_DATA), or be an s3://, gs:// or az:// URL"
)


def _local_store(settings: Settings, folder: str) -> None:
    """A local checkpoint store must lie under the server's data folder (made if missing): 422
    otherwise, with one message whatever is there, so the answer tells nothing of the
    server's files (``qlap experiment --checkpoints`` takes any folder)."""
    root = Path(os.path.realpath(settings.data_dir))
    path = Path(os.path.realpath(folder))
    if path != root and root not in path.parents:
        raise HTTPException(422, LOCAL_STORE)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        raise HTTPException(422, LOCAL_STORE) from None
    if not path.is_dir():
        raise HTTPException(422, LOCAL_STORE)


def _execution(body: StudyCreate) -> list[str]:
    """The ``qlap experiment`` options of how a study runs (not part of its config)."""
    options = ["--backend", body.backend, "--keep-checkpoints", str(body.keep_checkpoints)]
    if body.ray_address:
        options += ["--ray-address", body.ray_address]
    if body.checkpoints:
        options += ["--checkpoints", body.checkpoints]
    return options


def start_process(
    settings: Settings, study_id: int, workers: int, options: list[str] | None = None
) -> subprocess.Popen:
    """Start ``qlap experiment --resume ID`` detached, its output in ``studies/study-ID.log``;
    ``options`` say how it runs (backend, cluster, checkpoint store)."""
    folder = Path(settings.data_dir) / "studies"
    folder.mkdir(parents=True, exist_ok=True)
    command = [
        sys.executable,
        "-m",
        "app.cli",
        "experiment",
        "--resume",
        str(study_id),
        "--workers",
        str(workers),
        "--no-progress",
        *(options or []),
    ]
    environment = {
        **os.environ,
        "QLAP_DB": str(settings.db_path),
        "QLAP_DATA": str(settings.data_dir),
        "QLAP_LOG_EVERY": str(settings.log_every),
    }
    with (folder / f"study-{study_id}.log").open("ab") as output:
        return subprocess.Popen(
            command,
            stdout=output,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=environment,
            start_new_session=True,
        )


@router.get("/studies", response_model=list[Study])
def list_studies(settings: SettingsDep) -> list[Study]:
    """Every study, newest first."""
    return [_model(settings, r) for r in study.list_studies(settings.db_path)]


@router.get("/studies/{key}", response_model=Study)
def get_study(key: StudyKey, settings: SettingsDep) -> Study:
    """One study by id or name; 404 when unknown."""
    return _model(settings, _study(settings, key))


@router.get("/studies/{key}/summary")
def get_summary(key: StudyKey, settings: SettingsDep) -> dict:
    """The study's curves for Figs. 3–6 (mean ± s.e. per condition), areas, Welch's test."""
    record = _study(settings, key)
    return report.study_summary(record, study.study_data(settings.db_path, record))


@router.get(
    "/studies/{key}/agents.csv",
    responses={
        200: {
            "description": "one row per agent and evaluation",
            "content": {"text/csv": {"schema": {"type": "string"}}},
        }
    },
)
def get_csv(key: StudyKey, settings: SettingsDep) -> PlainTextResponse:
    """The per-agent CSV of the report."""
    record = _study(settings, key)
    handle = io.StringIO()
    report.csv_rows(study.study_data(settings.db_path, record), handle, record.id)
    return PlainTextResponse(handle.getvalue(), media_type="text/csv")


@router.post("/studies/{key}/stop", response_model=Study)
def stop_study(key: StudyKey, settings: SettingsDep) -> Study:
    """Ask a running study to stop (its agents checkpoint); 409 when it is not running."""
    record = _study(settings, key)
    if record.status != "running" or not record.process_alive or record.pid is None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"study {record.id} is not running")
    os.kill(record.pid, signal.SIGTERM)
    return _model(settings, record)


@router.post("/studies/{key}/resume", response_model=Study)
def resume_study(
    key: StudyKey,
    settings: SettingsDep,
    manager: Manager,
    workers: Annotated[int, Query(ge=1, le=MAX_WORKERS)] = os.cpu_count() or 1,
) -> Study:
    """Start an unfinished study's process again; 409 when it is running or finished, 429 when
    its workers do not fit the process budget."""
    record = _study(settings, key)
    if record.status == "finished" or _model(settings, record).alive:
        raise HTTPException(
            status.HTTP_409_CONFLICT, f"study {record.id} is {record.status}; nothing to resume"
        )
    manager.start_study(record.id, workers, lambda: start_process(settings, record.id, workers))
    return _model(settings, record)
