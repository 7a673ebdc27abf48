"""The paper's experiment: *transfer* vs *non-transfer*, N agents each (§9; the paper's
Section IV.C; docs/design.md).

A study is a :class:`StudyConfig`; each of its agents is one :class:`app.runs.loop.RunLoop` run with
a seed derived from the study's seed, executed on a local process pool (default) or on Ray.
Every run writes into the SQLite log as part of the study, checkpoints as it goes, and a study
run again (same name) picks up each unfinished agent from its last checkpoint.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from app.studies import study
from app.studies.agents import AgentTask, _init_worker, _run_agent_on_ray, run_agent
from app.studies.sink import Sink
from app.studies.store import CheckpointStore, StoreError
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


def tasks_of(
    study_id: int, name: str, config: StudyConfig, settings, store: str | None = None
) -> list[AgentTask]:
    """One task per agent per condition, conditions interleaved so both progress together."""
    return [
        AgentTask(
            store or str(settings.checkpoint_root),
            study_id,
            name,
            condition,
            index,
            config,
            settings.log_every,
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
    if running and record.process_alive:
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
    store: str | None = None,
) -> list[dict]:
    """Run (or resume) every agent of the study ``record``; its status follows in the log.

    ``store``: where the agents' checkpoints go (a folder or an fsspec URL; default the
    settings' checkpoint folder); ``keep_checkpoints`` acknowledged ones are kept per run."""

    config = StudyConfig.from_dict(record.config)
    root = _checkpoint_store(record, settings, store)
    study.set_status(settings.db_path, record.id, "running")
    try:
        tasks = tasks_of(record.id, record.name, config, settings, root)
        outcomes = run_tasks(
            tasks, workers, backend, on_poll, ray_address, settings.db_path, keep_checkpoints
        )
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


def _checkpoint_store(record, settings, store: str | None) -> str:
    """The study's checkpoint store: the one it was first run with, recorded in the log; a
    resume that names another is refused (its agents would not find their checkpoints)."""
    chosen = record.checkpoints or store or str(settings.checkpoint_root)
    if store is not None and record.checkpoints is not None and store != record.checkpoints:
        raise StudyError(
            f"study {record.id} keeps its checkpoints in {record.checkpoints!r}; resume it "
            "with that store (or without --checkpoints)"
        )
    try:
        CheckpointStore(chosen)  # a store that cannot be used is refused before anything runs
    except StoreError as error:
        raise StudyError(str(error)) from None
    if record.checkpoints is None:
        study.set_checkpoints(settings.db_path, record.id, chosen)
    return chosen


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
    db_path: str | Path | None = None,
    keep_checkpoints: int = 1,
) -> list[dict]:
    """Run the tasks ``workers`` at a time on ``backend``, this process alone writing the log
    at ``db_path`` (:mod:`app.studies.sink`); ``on_poll`` is called about every second
    (progress bars).  Returns each task's outcome, in order."""
    if backend not in BACKENDS:
        raise StudyError(f"backend must be one of {', '.join(BACKENDS)}, not {backend!r}")
    if db_path is None:
        raise StudyError("run_tasks needs the log's path (db_path)")
    from app import db

    stores = {task.checkpoint_root: CheckpointStore(task.checkpoint_root) for task in tasks}
    log = db.RunLog(db_path)
    try:
        prepared = [_prepare(log, stores[task.checkpoint_root], task) for task in tasks]
        todo = [task for task, status in prepared if status != "finished"]
        if todo:
            store = stores[todo[0].checkpoint_root]
            run = _run_on_ray if backend == "ray" else _run_on_processes
            run(todo, workers, on_poll, log, store, keep_checkpoints, ray_address)
        return [_outcome(log, task) for task, _ in prepared]
    finally:
        log.close()


def _prepare(log, store: CheckpointStore, task: AgentTask) -> tuple[AgentTask, str]:
    """The run's row (made when new) and status; a run logged before checkpoints were
    acknowledged gets its newest checkpoint within what the log holds acknowledged."""
    run_id, status = _find_or_create_run(log, task)
    if store.acknowledged(run_id) is None and store.steps(run_id):
        logged = _run_step(log, run_id)
        caught_up = [s for s in store.steps(run_id) if s <= logged]
        if caught_up:
            store.acknowledge(run_id, caught_up[-1], keep=0)
    return dataclasses.replace(task, run_id=run_id), status


def _run_on_processes(
    tasks: Sequence[AgentTask],
    workers: int,
    on_poll: Callable[[], None],
    log,
    store: CheckpointStore,
    keep: int,
    ray_address: str | None = None,
) -> None:
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    channel = context.Queue()
    sink = Sink(log, channel, store, keep)
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(tasks))),
        mp_context=context,
        initializer=_init_worker,
        initargs=(stop, os.getpid(), channel),
    )
    futures = [pool.submit(run_agent, task) for task in tasks]
    try:

        def poll() -> None:
            sink.drain()
            on_poll()

        _wait(futures, poll)
    except BaseException:
        # Ask the running agents to checkpoint and leave; queued ones never start. What the
        # ones that ran logged on their way out is written before this process goes.
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        started = {t.run for t, f in zip(tasks, futures, strict=True) if not f.cancelled()}
        sink.wait_for(started, timeout=10.0)
        raise
    pool.shutdown(wait=True)
    sink.wait_for({task.run for task in tasks}, timeout=60.0)
    channel.close()


def _wait(futures: list, on_poll: Callable[[], None]) -> None:
    pending = set(futures)
    last_poll = 0.0
    while pending:
        done, pending = concurrent.futures.wait(pending, timeout=POLL_SECONDS)
        if time.monotonic() - last_poll >= POLL_SECONDS or not pending:
            on_poll()
            last_poll = time.monotonic()
        for future in done:
            future.result()


def _run_on_ray(
    tasks: Sequence[AgentTask],
    workers: int,
    on_poll: Callable[[], None],
    log,
    store: CheckpointStore,
    keep: int,
    address: str | None = None,
) -> None:
    try:
        import ray
        from ray.util.queue import Queue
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
    try:
        channel = Queue()
        sink = Sink(log, channel, store, keep, local_pids=False)
        # A task whose worker died (a node lost, a process killed) runs again: the agent
        # resumes from its acknowledged checkpoint and the driver drops what came after it.
        remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_run_agent_on_ray)
        refs = [remote.remote(task, channel) for task in tasks]
        pending = list(refs)
        last_poll = 0.0
        while pending:
            _, pending = ray.wait(pending, num_returns=len(pending), timeout=POLL_SECONDS)
            sink.drain()
            if time.monotonic() - last_poll >= 1.0 or not pending:
                on_poll()
                last_poll = time.monotonic()
        ray.get(refs)
        sink.wait_for({task.run for task in tasks}, timeout=60.0)
    finally:
        if started_here:
            ray.shutdown()


POLL_SECONDS = 0.2
"""How often the driver drains the agents' log (and at most how long a row waits)."""
RAY_RETRIES = 3
"""Times Ray runs an agent's task again after its worker died."""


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


def _run_step(log, run_id: int) -> int:
    return int(next(log.db.query("select step from runs where id = ?", [run_id]))["step"] or 0)


def _outcome(log, task: AgentTask) -> dict:
    """A task's outcome as the log has it (the driver's view, whatever happened to the
    agent's process)."""
    row = next(log.db.query("select status, step from runs where id = ?", [task.run]))
    status = row["status"]
    if status not in ("finished", "failed"):
        status = "interrupted"
    return {
        "run_id": task.run,
        "condition": task.condition,
        "index": task.index,
        "status": status,
        "step": int(row["step"] or 0),
    }
