"""The paper's experiment: *transfer* vs *non-transfer*, N agents each (§9; the paper's
Section IV.C; docs/design.md).

A study is a :class:`StudyConfig`; each of its agents is one :class:`app.runs.loop.RunLoop` run with
a seed derived from the study's seed, executed on a local process pool (default) or on Ray.
Every run writes into the SQLite log as part of the study, checkpoints as it goes, and a study
run again (same name) picks up each unfinished agent from its last checkpoint.
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from app.runs.processes import pid_alive
from app.studies import study
from app.studies.study import (  # noqa: F401  (the study's config, re-exported)
    BACKENDS,
    CONDITIONS,
    TASK_VARIABLES,
    StudyConfig,
    StudyError,
    agent_seed,
    check_config,
    paired_evaluation_seed,
    phase_offset,
    run_config,
)


@dataclass(frozen=True)
class AgentTask:
    """Everything a worker needs to run (or resume) one agent of a study; picklable."""

    db_path: str
    checkpoint_root: str
    study_id: int
    study_name: str
    condition: str
    index: int
    config: StudyConfig
    log_every: int
    keep_checkpoints: int = 1
    """Agent checkpoints kept per run, newest first; 0 keeps all (about 60 MB each late on)."""

    @property
    def run_name(self) -> str:
        """The run's name in the log, unique within the study."""
        return f"{self.study_name}/{self.condition}/{self.index}"


def tasks_of(
    study_id: int, name: str, config: StudyConfig, settings, keep_checkpoints: int = 1
) -> list[AgentTask]:
    """One task per agent per condition, conditions interleaved so both progress together."""
    return [
        AgentTask(
            str(settings.db_path),
            str(settings.checkpoint_root),
            study_id,
            name,
            condition,
            index,
            config,
            settings.log_every,
            keep_checkpoints,
        )
        for index in range(config.agents)
        for condition in config.conditions
    ]


# --- a whole study -------------------------------------------------------------------------


def open_study(db_path: str | Path, config: StudyConfig, name: str | None = None):
    """The study called ``name`` (default :meth:`StudyConfig.default_name`): created when new,
    found when it exists with the same config (to be resumed); :class:`StudyError` otherwise."""

    name = name or config.default_name()
    try:
        record = study.find_study(db_path, name)
    except study.StudyNotFound:
        return study.create_study(db_path, name, config.to_dict())
    if StudyConfig.from_dict(record.config) != config:
        raise StudyError(
            f"study {name!r} exists with another config; resume it with --resume {record.id} "
            "or choose another --name"
        )
    running = record.status == "running" and record.pid and record.pid != os.getpid()
    if running and pid_alive(record.pid):
        raise StudyError(f"study {name!r} is already running (pid {record.pid})")
    return record


def run_study(
    record,
    settings,
    workers: int,
    backend: str = "process",
    on_poll: Callable[[], None] = lambda: None,
    ray_address: str | None = None,
    keep_checkpoints: int = 1,
) -> list[dict]:
    """Run (or resume) every agent of the study ``record``; its status follows in the log."""

    config = StudyConfig.from_dict(record.config)
    study.set_status(settings.db_path, record.id, "running")
    try:
        tasks = tasks_of(record.id, record.name, config, settings, keep_checkpoints)
        outcomes = run_tasks(tasks, workers, backend, on_poll, ray_address)
    except BaseException as error:
        interrupted = isinstance(error, KeyboardInterrupt | SystemExit)
        study.set_status(
            settings.db_path,
            record.id,
            "interrupted" if interrupted else "failed",
            error=None if interrupted else f"{type(error).__name__}: {error}",
        )
        raise
    study.set_status(settings.db_path, record.id, outcome_status(outcomes))
    return outcomes


def outcome_status(outcomes: Sequence[dict]) -> str:
    """A study's status from its agents': finished when all are, failed when any failed."""
    statuses = {o["status"] for o in outcomes}
    if statuses <= {"finished"}:
        return "finished"
    return "failed" if "failed" in statuses else "interrupted"


# --- execution -----------------------------------------------------------------------------


def run_tasks(
    tasks: Sequence[AgentTask],
    workers: int,
    backend: str = "process",
    on_poll: Callable[[], None] = lambda: None,
    ray_address: str | None = None,
) -> list[dict]:
    """Run the tasks ``workers`` at a time on ``backend``; ``on_poll`` is called about every
    second (progress bars).  Returns each task's outcome, in order."""
    if backend == "ray":
        return _run_on_ray(tasks, workers, on_poll, ray_address)
    if backend != "process":
        raise StudyError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    return _run_on_processes(tasks, workers, on_poll)


def _run_on_processes(
    tasks: Sequence[AgentTask], workers: int, on_poll: Callable[[], None]
) -> list[dict]:
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(tasks))),
        mp_context=context,
        initializer=_init_worker,
        initargs=(stop, os.getpid()),
    )
    futures = [pool.submit(run_agent, task) for task in tasks]
    try:
        _wait(futures, on_poll)
    except BaseException:
        # Ask the running agents to checkpoint and leave; queued ones never start.
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return [f.result() for f in futures]


def _wait(futures: list, on_poll: Callable[[], None]) -> None:
    pending = set(futures)
    while pending:
        done, pending = concurrent.futures.wait(pending, timeout=1.0)
        on_poll()
        for future in done:
            future.result()


def _run_on_ray(
    tasks: Sequence[AgentTask], workers: int, on_poll: Callable[[], None], address: str | None
) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise StudyError("the ray backend needs Ray: pip install 'qlap[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address,
            num_cpus=None if address else workers,
            include_dashboard=False,
            log_to_driver=False,
        )
    remote = ray.remote(num_cpus=1, max_retries=0)(run_agent)
    try:
        refs = [remote.remote(task) for task in tasks]
        pending = list(refs)
        while pending:
            _, pending = ray.wait(pending, num_returns=len(pending), timeout=1.0)
            on_poll()
        return ray.get(refs)
    finally:
        if started_here:
            ray.shutdown()


# --- one agent, inside a worker ----------------------------------------------------------

_STOP = None
_PARENT: int | None = None


_BUSY = threading.Event()
ORPHAN_GRACE_SECONDS = 60.0
"""How long an orphaned worker waits for its agent to checkpoint-and-stop before it exits."""


def _init_worker(stop, parent_pid: int) -> None:
    """Pool initializer: the stop event, the parent to watch, and Ctrl-C left to the parent."""
    global _STOP, _PARENT
    _STOP, _PARENT = stop, parent_pid
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), daemon=True).start()


def _exit_when_orphaned(parent_pid: int) -> None:
    """An idle pool worker blocks on its task queue forever once the parent is killed: leave.

    A running agent notices the parent's death itself (``Watch``) and stops; this waits for it.
    """
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    deadline = time.monotonic() + ORPHAN_GRACE_SECONDS
    while _BUSY.is_set() and time.monotonic() < deadline:
        time.sleep(0.1)
    os._exit(0)


def _abandoned() -> bool:
    """The study was stopped or its process died: queued agents must not start."""
    stopped = _STOP is not None and _STOP.is_set()
    return stopped or (_PARENT is not None and os.getppid() != _PARENT)


def run_agent(task: AgentTask) -> dict:
    """Run one agent to its end (resuming from its checkpoint when it has one), logging into
    the study; returns ``{"run_id", "condition", "index", "status", "step"}``.  A crash marks
    the run ``failed`` with its error and does not stop the study's other agents."""
    from app import db

    if _abandoned():
        return {
            "run_id": None,
            "condition": task.condition,
            "index": task.index,
            "status": "interrupted",
            "step": None,
        }
    _BUSY.set()
    log = db.RunLog(task.db_path)
    run_id = None
    try:
        run_id, status = _find_or_create_run(log, task)
        if status != "finished":
            status = _resume_and_drive(log, run_id, task)
        return _outcome(run_id, task, status, _run_step(log, run_id))
    except Exception as error:
        if run_id is None:
            raise
        log.set_status(run_id, "failed", error=_describe(error))
        return _outcome(run_id, task, "failed", _run_step(log, run_id))
    finally:
        log.close()
        _BUSY.clear()


def _resume_and_drive(log, run_id: int, task: AgentTask) -> str:
    """Build the loop from the run's latest checkpoint (if any), run it; its final status."""
    from app.runs.loop import RunLoop
    from app.runs.record import SceneRecorder
    from app.runs.worker import Watch

    checkpoint_dir = Path(task.checkpoint_root) / f"run-{run_id}"
    config = run_config(task.config, task.condition, task.index)
    loop = RunLoop(config, checkpoint_dir=checkpoint_dir, resume=_has_checkpoint(checkpoint_dir))
    try:
        _forget_after(log, run_id, loop.t)
        log.update_run(run_id, pid=os.getpid(), checkpoint=str(checkpoint_dir), step=loop.t)
        log.set_status(run_id, "running")

        scene = SceneRecorder(run_id) if hasattr(loop.world, "block_pose") else None
        if scene is not None:
            log.forget_scene(run_id, after=loop.t)
        watch = Watch(_STOP, _PARENT)

        def should_stop() -> bool:
            if scene is not None:
                scene.capture(loop.agent.t, loop.world, loop.agent)
            return watch()

        def on_progress(snapshot: dict) -> None:
            log.log_metrics(run_id, snapshot)
            if scene is not None:
                log.log_scene(scene.take_rows())
            log.update_run(run_id, step=int(snapshot["step"]))  # flushes the metrics row too

        if loop.t > 0:
            on_progress(loop.snapshot())
        loop.run(
            should_stop=should_stop,
            on_progress=on_progress,
            progress_every=math.gcd(task.log_every, task.config.evaluate_every),
            on_evaluation=lambda step, result: log.log_evaluation(run_id, step, result),
            on_checkpoint=lambda path: prune_checkpoints(checkpoint_dir, task.keep_checkpoints),
        )
        status = "finished" if loop.t >= config.steps else "interrupted"
        if scene is not None:
            scene.capture(loop.agent.t, loop.world, loop.agent)
            log.log_scene(scene.take_rows())
        log.update_run(run_id, step=loop.t)
        log.set_status(run_id, status)
        return status
    finally:
        loop.close()


def _describe(error: BaseException) -> str:
    text = "".join(traceback.format_exception(error))
    return f"{type(error).__name__}: {error}\n\n{text[-4000:]}"


def _find_or_create_run(log, task: AgentTask) -> tuple[int, str]:
    rows = list(
        log.db.query(
            "select id, status from runs where study_id = ? and name = ?",
            [task.study_id, task.run_name],
        )
    )
    if rows:
        return int(rows[0]["id"]), rows[0]["status"]
    config = run_config(task.config, task.condition, task.index)
    run_id = log.create_run(
        config.to_dict(),
        name=task.run_name,
        study_id=task.study_id,
        condition=task.condition,
        steps=config.steps,
    )
    return run_id, "created"


def prune_checkpoints(directory: Path, keep: int) -> list[Path]:
    """Delete all but the newest ``keep`` agent checkpoints (``step-<t>.json``/``.npz``) in
    ``directory``; ``keep=0`` deletes none.  A resume needs only the newest."""
    if keep < 1:
        return []
    steps = sorted(
        int(p.stem.split("-", 1)[1])
        for p in directory.glob("step-*.json")
        if p.stem.split("-", 1)[1].isdigit()
    )
    removed = []
    for step in steps[:-keep]:
        for suffix in (".json", ".npz"):
            path = directory / f"step-{step}{suffix}"
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def _has_checkpoint(directory: Path) -> bool:
    return directory.is_dir() and any(directory.glob("*.json"))


def _forget_after(log, run_id: int, step: int) -> None:
    """Drop what was logged after the checkpoint being resumed from: it will be logged again."""
    with log.db.atomic():
        for table in ("metrics", "evaluations", "landmark_changes", "action_changes"):
            log.db.execute(f"delete from {table} where run_id = ? and step > ?", [run_id, step])


def _run_step(log, run_id: int) -> int:
    return int(next(log.db.query("select step from runs where id = ?", [run_id]))["step"] or 0)


def _outcome(run_id: int, task: AgentTask, status: str, step: int) -> dict:
    return {
        "run_id": run_id,
        "condition": task.condition,
        "index": task.index,
        "status": status,
        "step": step,
    }


def wall_time_per_agent_step(started: float, agent_steps: int) -> float:
    """Seconds of wall time per agent step (the README's speed figure)."""
    return (time.time() - started) / max(agent_steps, 1)
