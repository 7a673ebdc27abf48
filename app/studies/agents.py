"""One agent of a study, inside a worker process (a local pool's or a Ray node's).

:func:`run_agent` runs (or resumes, from its acknowledged checkpoint) one agent of an
:class:`AgentTask`, logging through a :class:`app.studies.sink.LogClient` to the study's
driver: it never opens the log.  It stops when the study is stopped or its driver died, in an
evaluation too (the cut evaluation is redone on resume, so the numbers do not change).
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from app.runs.processes import process_start
from app.studies.sink import LogClient
from app.studies.store import CheckpointStore
from app.studies.study import StudyConfig, run_config


@dataclass(frozen=True)
class AgentTask:
    """Everything a worker needs to run (or resume) one agent of a study; picklable.

    It holds no path to the log: only the driver writes it (:mod:`app.studies.sink`)."""

    checkpoint_root: str
    """The checkpoint store: a folder or an fsspec URL (:mod:`app.studies.store`)."""
    study_id: int
    study_name: str
    condition: str
    index: int
    config: StudyConfig
    log_every: int
    run_id: int | None = None
    """The run's row, made by the driver before the task is sent."""

    @property
    def run(self) -> int:
        """The run's id (a task is sent only once the driver has made its row)."""
        if self.run_id is None:
            raise RuntimeError(f"agent {self.run_name} has no run row yet")
        return self.run_id

    @property
    def run_name(self) -> str:
        """The run's name in the log, unique within the study."""
        return f"{self.study_name}/{self.condition}/{self.index}"


_STOP = None
_PARENT: int | None = None
_CHANNEL = None


_BUSY = threading.Event()
ORPHAN_GRACE_SECONDS = 60.0
"""How long an orphaned worker waits for its agent to checkpoint-and-stop before it exits."""


def _init_worker(stop, parent_pid: int, channel=None) -> None:
    """Pool initializer: the stop event, the parent to watch, the log's channel, and Ctrl-C
    left to the parent."""
    global _STOP, _PARENT, _CHANNEL
    _STOP, _PARENT, _CHANNEL = stop, parent_pid, channel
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


def _run_agent_on_ray(task: AgentTask, channel) -> dict:
    return run_agent(task, channel)


def run_agent(task: AgentTask, channel=None) -> dict:
    """Run one agent to its end (resuming from its acknowledged checkpoint when it has one),
    logging through ``channel`` (default: the pool worker's) to the driver; returns
    ``{"run_id", "condition", "index", "status", "step"}``.  A crash marks the run ``failed``
    with its error and does not stop the study's other agents."""
    client = LogClient(channel if channel is not None else _CHANNEL)
    if _abandoned():
        outcome = _agent_outcome(task, "interrupted", None)
        client.end(outcome)
        return outcome
    _BUSY.set()
    step = None
    try:
        status, step = _resume_and_drive(client, task)
        outcome = _agent_outcome(task, status, step)
    except Exception as error:
        client.set_status(task.run, "failed", error=_describe(error))
        outcome = _agent_outcome(task, "failed", step)
    finally:
        _BUSY.clear()
    client.end(outcome)
    return outcome


def _agent_outcome(task: AgentTask, status: str, step: int | None) -> dict:
    return {
        "run_id": task.run,
        "condition": task.condition,
        "index": task.index,
        "status": status,
        "step": step,
    }


def _resume_and_drive(log, task: AgentTask) -> tuple[str, int]:
    """Build the loop from the run's acknowledged checkpoint (if any), run it; its final
    status and step."""
    from app.runs.loop import RunLoop
    from app.runs.record import SceneRecorder
    from app.runs.worker import StopRequested, Watch, interruptible_evaluations

    run_id = task.run
    store = CheckpointStore(task.checkpoint_root)
    folder, resume = store.prepare(run_id)
    config = run_config(task.config, task.condition, task.index)
    loop = RunLoop(config, checkpoint_dir=folder, resume=resume)
    try:
        log.forget_after(run_id, loop.t)
        log.update_run(
            run_id,
            pid=os.getpid(),
            pid_started=process_start(),
            checkpoint=store.run_path(run_id),
            step=loop.t,
        )
        log.set_status(run_id, "running")

        scene = SceneRecorder(run_id) if hasattr(loop.world, "block_pose") else None
        if scene is not None:
            log.forget_scene(run_id, after=loop.t)
        watch = Watch(_STOP, _PARENT)
        # a stop cuts an evaluation short: the agent resumes from its checkpoint and evaluates
        # that step again (the same numbers), so nothing of it is logged now
        interruptible_evaluations(loop, watch)

        def should_stop() -> bool:
            if scene is not None:
                scene.capture(loop.agent.t, loop.world, loop.agent)
            return watch()

        def on_progress(snapshot: dict) -> None:
            log.log_metrics(run_id, snapshot)
            if scene is not None:
                log.log_scene(scene.take_rows())
            log.update_run(run_id, step=int(snapshot["step"]))  # flushes the metrics row too

        def on_checkpoint(path: Path) -> None:
            store.push(run_id, folder, loop.t)
            log.checkpoint(run_id, loop.t)

        if loop.t > 0:
            on_progress(loop.snapshot())
        try:
            loop.run(
                should_stop=should_stop,
                on_progress=on_progress,
                progress_every=math.gcd(task.log_every, task.config.evaluate_every),
                on_evaluation=lambda step, result: log.log_evaluation(run_id, step, result),
                on_checkpoint=on_checkpoint,
            )
        except StopRequested:
            pass
        status = "finished" if loop.t >= config.steps else "interrupted"
        if scene is not None:
            scene.capture(loop.agent.t, loop.world, loop.agent)
            log.log_scene(scene.take_rows())
        log.update_run(run_id, step=loop.t)
        log.set_status(run_id, status)
        return status, loop.t
    finally:
        loop.close()
        store.finish(run_id, folder)


def _describe(error: BaseException) -> str:
    text = "".join(traceback.format_exception(error))
    return f"{type(error).__name__}: {error}\n\n{text[-4000:]}"
