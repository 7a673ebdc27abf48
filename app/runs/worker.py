"""The worker process: one run, one world, one agent (docs/design.md).

:func:`run_worker` is the target of a spawned process and works for any
:class:`app.runs.loop.RunConfig`.  It builds the world and the agent inside itself, runs the
loop, and writes the log through :class:`app.db.RunLog`.  It exits when the stop event is set
(status ``stopped``, after a final checkpoint and a flush), when the step budget is spent
(``finished``), or when its parent dies (``interrupted``); an exception marks the run
``failed`` with the error text.  Logging happens every ``log_every`` steps in one transaction,
so it does not slow learning.  Workers need no viser: the 3D view reads the recorded scene in
the serving process (app/view/).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
import traceback
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event
from pathlib import Path
from typing import Any

from app.db import RunLog
from app.runs.loop import RunConfig, RunLoop
from app.runs.memory import limit_memory, memory_error_reason
from app.runs.pace import Pacer
from app.runs.record import SceneRecorder

WATCH_EVERY = 0.1
"""Seconds between looks at the stop event and the parent (cheap, but not free per step)."""
STRUCTURE_SHARE = 0.01
"""Most share of wall time spent taking the agent's full structure for the log."""


@dataclass(frozen=True)
class WorkerSpec:
    """What a worker needs: the run's id and config, where to log and checkpoint."""

    run_id: int
    db_path: str
    config: RunConfig
    checkpoint_dir: str | None = None
    log_every: int = 500
    parent_pid: int | None = None
    resume: bool = False
    """Continue from the newest checkpoint in ``checkpoint_dir`` (``POST .../resume``)."""
    record: bool = True
    """Record the scene every step (:mod:`app.runs.record`) for the dashboard's 3D timeline."""
    memory_limit: int | None = None
    """The OS limit of the worker's memory in bytes (``QLAP_RUN_MEMORY``; app/runs/memory.py)."""


STARTING, STEPPING, FINISHING = 0, 1, 2
"""The worker's phase, which it keeps in a shared byte for its manager: building its world and
agent (allocating their buffers, loading a checkpoint), stepping (learning, evaluating and
checkpointing included), and finishing after a stop (its final progress and checkpoint)."""
PHASES = {STARTING: "starting", STEPPING: "stepping", FINISHING: "finishing"}


class Watch:
    """Decides when the loop must stop: stop event, step budget, parent death."""

    def __init__(self, stop_event: Event | None, parent_pid: int | None):
        self.stop_event = stop_event
        self.parent_pid = parent_pid
        self.reason: str | None = None
        self._next_look = 0.0

    def __call__(self) -> bool:
        now = time.monotonic()
        if now < self._next_look:
            return self.reason is not None
        self._next_look = now + WATCH_EVERY
        if self.stop_event is not None and self.stop_event.is_set():
            self.reason = "stopped"
        elif self.parent_pid is not None and os.getppid() != self.parent_pid:
            self.reason = "interrupted"
        return self.reason is not None


class Recorder:
    """Turns the loop's progress into log rows: metrics, landmark and action changes (motor
    actions, closed from the start, are left out of the changes, as from the status counts).

    A metrics row every interval is cheap; the agent's full structure (every DBN, plan and
    action) grows with the agent, so it is taken only while it costs at most
    :data:`STRUCTURE_SHARE` of wall time (and always at the end), and action changes are dated
    to the interval where it was taken.
    """

    def __init__(self, log: RunLog, run_id: int, scene: SceneRecorder | None = None):
        self.log = log
        self.run_id = run_id
        self.scene = scene
        self.landmarks: dict[str, list[float]] = {}
        self.action_status: dict[str, str] = {}
        self.last_snapshot: dict[str, Any] = {}
        self._next_structure = 0.0

    def progress(self, loop: RunLoop, snapshot: Mapping[str, Any], final: bool = False) -> None:
        """Log one metrics row, the changes since the last, maybe the structure; one transaction."""
        step = int(snapshot["step"])
        self.last_snapshot = dict(snapshot)
        self.log.log_metrics(self.run_id, snapshot)
        self._landmark_changes(step, snapshot.get("landmarks") or {})
        if final or time.monotonic() >= self._next_structure:
            self._structure(loop, step)
        self.log.log_step(self.run_id, step)
        self._scene_rows()
        self.log.flush()

    def finish(self, loop: RunLoop) -> None:
        """Log the structure at the last logged step."""
        self._structure(loop, loop.t)
        self._scene_rows()
        self.log.flush()

    def _scene_rows(self) -> None:
        if self.scene is not None:
            self.log.log_scene(self.scene.take_rows())

    def write_scene(self) -> None:
        """Write the scene recorded since the last write now (between log intervals)."""
        self._scene_rows()
        self.log.flush()

    def _structure(self, loop: RunLoop, step: int) -> None:
        started = time.monotonic()
        structure = loop.agent.structure()
        self._action_changes(step, structure.get("actions") or [])
        self.log.log_structure(self.run_id, step, structure)
        self._next_structure = started + (time.monotonic() - started) / STRUCTURE_SHARE

    def _landmark_changes(self, step: int, landmarks: Mapping[str, list[float]]) -> None:
        for variable, values in landmarks.items():
            before = set(self.landmarks.get(variable, []))
            after = set(values)
            for value in sorted(after - before):
                self.log.log_landmark_change(self.run_id, step, variable, value, "added")
            for value in sorted(before - after):
                self.log.log_landmark_change(self.run_id, step, variable, value, "removed")
        self.landmarks = {variable: list(values) for variable, values in landmarks.items()}

    def _action_changes(self, step: int, actions: list[Mapping[str, Any]]) -> None:
        now = {str(a["name"]): str(a["status"]) for a in actions if not a.get("motor")}
        for name, status in now.items():
            previous = self.action_status.get(name)
            if status != previous:
                self.log.log_action_change(self.run_id, step, name, status, previous)
        for name in set(self.action_status) - set(now):
            self.log.log_action_change(self.run_id, step, name, "deleted", self.action_status[name])
        self.action_status = now


def run_worker(
    spec: WorkerSpec, stop_event: Event | None = None, reason: Any = None, phase: Any = None
) -> str:
    """Run one run to its end and return its final status (the target of a spawned process).

    A crash is logged as the run's ``failed`` status with a one-line reason (the traceback goes
    to stderr, never into the log the API shows).  When even that write fails (a full disk, a
    read-only database) the reason goes into ``reason`` (a shared byte array, when given) and
    the run manager writes it once it can.  ``phase`` (a shared byte, when given) is kept at
    :data:`STARTING`, :data:`STEPPING` or :data:`FINISHING`."""
    log = loop = None
    _set_phase(phase, STARTING)
    try:
        log = RunLog(spec.db_path)
        log.update_run(spec.run_id, pid=os.getpid())
        checkpoints = Path(spec.checkpoint_dir) if spec.checkpoint_dir else None
        loop = RunLoop(spec.config, checkpoint_dir=checkpoints, resume=spec.resume)
        log.set_status(spec.run_id, "running")
        _set_phase(phase, STEPPING)
        status = _drive(spec, loop, log, Watch(stop_event, spec.parent_pid), phase)
        log.set_status(spec.run_id, status)
        return status
    except BaseException as error:  # a crash of any kind must reach the log
        if isinstance(error, MemoryError):
            loop = None  # what it holds is freed before the failure is written
            text = memory_error_reason(error, spec.memory_limit)
        else:
            text = _describe(error)
        if reason is not None:
            _put_reason(reason, text)  # first: it needs no memory
        traceback.print_exception(error, file=sys.stderr)
        _record_failure(spec, log, text, reason)
        if isinstance(error, Exception):
            return "failed"
        raise
    finally:
        _close(loop, log)


def _record_failure(spec: WorkerSpec, log: RunLog | None, text: str, reason: Any) -> None:
    if reason is not None:
        _put_reason(reason, text)
    if log is None:
        return
    log.discard_pending()  # the write that failed must not fail the status write too
    try:
        log.set_status(spec.run_id, "failed", error=text)
    except Exception as error:
        if reason is not None:
            _put_reason(reason, f"{text}; the log could not be written either: {error}")


def _put_reason(reason: Any, text: str) -> None:
    data = text.encode("utf-8", "replace")[: len(reason) - 1]
    reason[: len(data)] = data
    reason[len(data)] = 0


def _set_phase(phase: Any, value: int) -> None:
    if phase is not None:
        phase.value = value


def _drive(spec: WorkerSpec, loop: RunLoop, log: RunLog, watch: Watch, phase: Any = None) -> str:
    scene = _scene_recorder(spec, loop, log)
    recorder = Recorder(log, spec.run_id, scene)
    pacer = Pacer(lambda: _pace(log, spec.run_id))
    checkpointed_at: list[int] = []
    world, agent = loop.world, loop.agent

    def should_stop() -> bool:  # called before every step: the state after the last one
        if scene is not None:
            scene.capture(agent.t, world, agent)
            if pacer.pace is not None and scene.due():  # a slow run: its record each half second
                recorder.write_scene()
        pacer.wait()
        return watch()

    def on_evaluation(step: int, result: Any) -> None:
        log.log_evaluation(spec.run_id, step, result)

    def on_checkpoint(path: Any) -> None:
        checkpointed_at.append(loop.t)
        log.update_run(spec.run_id, checkpoint=str(path))

    interruptible_evaluations(loop, watch)
    try:
        loop.run(
            should_stop=should_stop,
            on_progress=lambda snapshot: recorder.progress(loop, snapshot),
            progress_every=spec.log_every,
            on_evaluation=on_evaluation,
            on_checkpoint=on_checkpoint,
        )
    except StopRequested:
        pass  # an evaluation left half way: not logged; the run stops at its step
    _set_phase(phase, FINISHING)
    if scene is not None:
        scene.capture(agent.t, world, agent)  # the last step (the loop ends before a look)
    _final_progress(loop, recorder)
    if not checkpointed_at or checkpointed_at[-1] != loop.t:
        _final_checkpoint(spec, loop, log)  # finished, stopped or orphaned: resumable
    return watch.reason or "finished"


def _scene_recorder(spec: WorkerSpec, loop: RunLoop, log: RunLog) -> SceneRecorder | None:
    """The scene recorder, when asked for and the world can be recorded; a resumed run first
    drops the record after its checkpoint's step (it is run again)."""
    if not spec.record or not hasattr(loop.world, "block_pose"):
        return None
    if spec.resume:
        log.forget_scene(spec.run_id, after=loop.t)
    return SceneRecorder(spec.run_id)


def _pace(log: RunLog, run_id: int) -> float | None:
    row = log.db.execute("select pace from runs where id = ?", [run_id]).fetchone()
    return float(row[0]) if row and row[0] else None


class StopRequested(Exception):
    """Raised inside an evaluation's world step once the run must stop (a stop request, or the
    parent is gone), so a stop does not wait for the evaluation's episodes to end."""


def interruptible_evaluations(loop: RunLoop, watch: Watch) -> None:
    """Make the evaluation world (built on the first evaluation) look at ``watch`` before each
    of its steps, at most every :data:`WATCH_EVERY` seconds, and raise :class:`StopRequested`.

    Only the evaluation is cut short: it runs on a frozen copy of the agent, so the agent the
    final checkpoint saves is the one of the evaluation's step; that evaluation is not logged
    (a resumed run does not repeat it)."""
    make_world = loop._make_world

    def make_interruptible(*args: Any, **kwargs: Any) -> Any:
        world = make_world(*args, **kwargs)
        step = world.step

        def step_unless_stopped(*step_args: Any, **step_kwargs: Any) -> Any:
            if watch():
                raise StopRequested(watch.reason)
            return step(*step_args, **step_kwargs)

        world.step = step_unless_stopped
        return world

    loop._make_world = make_interruptible


def _final_checkpoint(spec: WorkerSpec, loop: RunLoop, log: RunLog) -> None:
    """Checkpoint the run's last step; a failure is logged as its error, but the run keeps its
    status (the log already holds every step)."""
    try:
        path = loop.checkpoint()
    except Exception as error:  # say why there is no checkpoint
        log.update_run(spec.run_id, error=f"final checkpoint failed: {_describe(error)}")
        return
    if path is not None:
        log.update_run(spec.run_id, checkpoint=str(path))


def _final_progress(loop: RunLoop, recorder: Recorder) -> None:
    """Log the last step (its row, unless the last interval ended there) and the structure."""
    if loop.t != int(recorder.last_snapshot.get("step", -1)):
        recorder.progress(loop, loop.snapshot(), final=True)
    else:
        recorder.finish(loop)


def _describe(error: BaseException) -> str:
    """``Type: message`` (one line, at most 500 characters): what the API shows."""
    text = f"{type(error).__name__}: {error}".replace("\n", " ")
    return text if len(text) <= 500 else text[:497] + "..."


def _close(loop: Any, log: RunLog | None) -> None:
    for closer in (
        getattr(loop, "close", None),
        getattr(log, "close", None),
    ):
        if closer is not None:
            try:
                closer()
            except Exception:  # closing must not hide the run's own outcome
                pass


def worker_main(spec: WorkerSpec, stop_event: Event, reason: Any = None, phase: Any = None) -> None:
    """A spawned worker's entry point: Ctrl-C reaches the whole process group, but only the
    parent decides when a run stops (it sets the stop event), so the worker ignores SIGINT.
    It runs under the OS memory limit of its spec (an allocation past it is a
    ``MemoryError``: the run fails, nothing else does)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_memory(spec.memory_limit)
    run_worker(spec, stop_event, reason, phase)


REASON_BYTES = 2048
"""Size of the shared array a worker leaves its failure reason in."""


_SHARED: weakref.WeakKeyDictionary[BaseProcess, tuple[Any, Any, Any]] = weakref.WeakKeyDictionary()
"""Each worker process's stop event, reason array and phase value, kept as long as the process
object (the child unpickles them at its start: they must outlive a caller that drops them)."""


def track(process: BaseProcess, stop_event: Any, reason: Any, phase: Any) -> None:
    """Keep ``process``'s shared objects with it (:func:`worker_phase` reads its phase)."""
    _SHARED[process] = (stop_event, reason, phase)


def start_worker(
    spec: WorkerSpec,
) -> tuple[BaseProcess, Event, Any]:
    """Spawn a worker process for ``spec``; return it, its stop event and its reason array
    (:func:`failure_reason` reads it).  Its phase (:data:`PHASES`): :func:`worker_phase`."""
    context = multiprocessing.get_context("spawn")
    stop_event = context.Event()
    reason = context.Array("c", REASON_BYTES, lock=False)
    phase = context.Value("b", STARTING, lock=False)
    process = context.Process(
        target=worker_main,
        args=(spec, stop_event, reason, phase),
        name=f"qlap-run-{spec.run_id}",
        daemon=True,
    )
    process.start()
    track(process, stop_event, reason, phase)
    return process, stop_event, reason


def worker_phase(process: BaseProcess) -> int | None:
    """The phase (:data:`PHASES`) a process of :func:`start_worker` is in (None: unknown)."""
    shared = _SHARED.get(process)
    return None if shared is None else int(shared[2].value)


def failure_reason(reason: Any) -> str | None:
    """What a worker left in its reason array, or ``None``."""
    text = bytes(reason.value).decode("utf-8", "replace") if reason is not None else ""
    return text or None
