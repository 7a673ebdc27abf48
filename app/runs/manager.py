"""The run manager: owns the worker processes of one app (docs/design.md).

It creates the run row, spawns the worker, stops it (stop event, then terminate after
``stop_timeout``), reaps dead workers (``failed`` with their exit code when they could not log
it), enforces one process budget (``QLAP_MAX_RUNS``) over its runs and the studies it starts,
resumes runs from their checkpoints and, on start, marks runs left ``running`` by a dead
process ``interrupted``.  :meth:`RunManager.shutdown` stops every worker, leaving no orphans.

A write to the log that fails (a full disk, a read-only database) never kills the manager: the
run whose worker died is kept as *unsettled* and written ``failed`` with its reason on the next
write that succeeds (the API shows it ``failed`` meanwhile), and the routers answer 503 with the
reason (:class:`DatabaseUnwritable`) while writes fail.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import sqlite3
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event
from pathlib import Path
from typing import TypeVar

from app import db as runlog
from app.db import ACTIVE_STATUSES, RunLog, RunNotFound
from app.runs.errors import (  # noqa: F401  (the manager's errors, imported from here)
    DatabaseUnwritable,
    RunLimitReached,
    RunNotActive,
    RunNotOwned,
    RunNotResumable,
    RunOfStudy,
    RunStillActive,
)
from app.runs.loop import RunConfig
from app.runs.memory import check_budget
from app.runs.pace import check_pace
from app.runs.processes import owner_alive, run_owner_gone
from app.runs.worker import (
    FINISHING,
    PHASES,
    WorkerSpec,
    failure_reason,
    start_worker,
    worker_phase,
)
from app.settings import Settings

T = TypeVar("T")

LOG = logging.getLogger("qlap.manager")
WRITE_ERRORS = (sqlite3.Error, OSError)
"""What a failed write to the log raises."""
RESUMABLE_STATUSES = ("interrupted", "failed", "stopped")

REAP_EVERY = 0.5
"""Seconds between looks at the workers for ones that died."""
STOP_WAIT = 2.0
"""Seconds a stop request waits for the worker before answering that it is still stopping."""
STOP_GRACE = 1.5
"""Seconds a worker gets to stop by itself; one still starting or stepping after that (in a
long allocation or learning step) is killed, so a stop ends a run within :data:`STOP_WAIT`
in every phase; one finishing (writing its final checkpoint) is waited for."""


OWNER_GONE = "the process running it is gone"


@dataclass
class Worker:
    """One spawned worker and its stop event."""

    run_id: int
    process: BaseProcess
    stop_event: Event
    reason: object = None
    """The shared array the worker leaves its failure reason in."""
    ended_by: str | None = None
    """Why the manager ended the process itself (a stop that took too long)."""


class RunManager:
    """Starts, stops and watches the runs of one app."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.log = RunLog(settings.db_path)
        self.write_error: str | None = None
        """Why the last write to the log failed, until one succeeds."""
        try:
            self.interrupted = runlog.mark_interrupted(self.log.db, owner_alive)
        except WRITE_ERRORS as error:
            self.interrupted = []
            self._failed_write(error)
        self._workers: dict[int, Worker] = {}
        self._unsettled: dict[int, str] = {}
        self._studies: dict[int, tuple[subprocess.Popen, int]] = {}
        self._lock = threading.RLock()
        self._closing = threading.Event()
        self._closed = False  # the log is closed (under the lock): background threads stop
        self._reaper = threading.Thread(target=self._reap_forever, name="qlap-reaper", daemon=True)
        self._reaper.start()

    # --- writing -----------------------------------------------------------------------

    def _failed_write(self, error: BaseException) -> DatabaseUnwritable:
        self.write_error = str(error) or type(error).__name__
        LOG.warning("the run log cannot be written: %s", self.write_error)
        return DatabaseUnwritable(self.write_error)

    def _write(self, action: Callable[[], T]) -> T:
        """Do one write to the log: :class:`DatabaseUnwritable` (and :attr:`write_error` set)
        when it fails, :attr:`write_error` cleared when it succeeds."""
        try:
            result = action()
        except WRITE_ERRORS as error:
            raise self._failed_write(error) from None
        self.write_error = None
        return result

    # --- the process budget --------------------------------------------------------------

    def budget_used(self) -> int:
        """Processes counted against ``QLAP_MAX_RUNS``: this server's runs, the workers of the
        studies it started, and the running agents of studies started elsewhere."""
        with self._lock:
            self._studies = {k: v for k, v in self._studies.items() if v[0].poll() is None}
            own = len(self._workers) + sum(workers for _, workers in self._studies.values())
            return own + self._foreign_study_agents()

    def _foreign_study_agents(self) -> int:
        placeholders = ",".join("?" for _ in ACTIVE_STATUSES)
        rows = self.log.db.execute(
            f"select study_id, pid, pid_started from runs where study_id is not null and "
            f"status in ({placeholders})",
            list(ACTIVE_STATUSES),
        ).fetchall()
        return sum(
            1
            for study_id, pid, started in rows
            if study_id not in self._studies and owner_alive(pid, started)
        )

    def _make_room(self, wanted: int) -> None:
        used = self.budget_used()
        if used + wanted > self.settings.max_runs:
            raise RunLimitReached(
                self.settings.max_runs, used, wanted, studies=used != len(self._workers)
            )

    def start_study(
        self, study_id: int, workers: int, spawn: Callable[[], subprocess.Popen]
    ) -> subprocess.Popen:
        """Start a study's process with ``spawn()`` if ``workers`` processes fit the budget
        (:class:`RunLimitReached` otherwise); its workers count until it exits."""
        with self._lock:
            self.reap()
            previous = self._studies.get(study_id)
            if previous is not None and previous[0].poll() is None:
                raise RunNotResumable(f"study {study_id} is running")
            self._make_room(workers)
            process = spawn()
            self._studies[study_id] = (process, workers)
            return process

    # --- starting ----------------------------------------------------------------------

    def start(
        self,
        config: RunConfig,
        name: str | None = None,
        study_id: int | None = None,
        condition: str | None = None,
        pace: float | None = None,
    ) -> int:
        """Create a run (at most ``pace`` steps a second, when given) and spawn its worker.

        :class:`app.runs.loop.RunConfigError` for a bad config, :class:`RunLimitReached` beyond
        the process budget, :class:`DatabaseUnwritable` when the log cannot be written.
        """
        config.validate()
        check_budget(config, self.settings.memory_budget, self.settings.log_every)
        with self._lock:
            self.reap()
            self._make_room(1)
            run_id = int(
                self._write(
                    lambda: self.log.create_run(
                        config.to_dict(),
                        name=name,
                        study_id=study_id,
                        condition=condition,
                        steps=config.steps,
                    )
                )
            )
            if pace is not None:
                self._write(lambda: self.log.update_run(run_id, pace=check_pace(pace)))
            self._spawn(run_id, config, resume=False)
            return run_id

    def _spawn(self, run_id: int, config: RunConfig, resume: bool) -> None:
        spec = WorkerSpec(
            run_id=run_id,
            db_path=str(self.settings.db_path),
            config=config,
            checkpoint_dir=str(self.checkpoint_dir(run_id)),
            log_every=self.settings.log_every,
            parent_pid=os.getpid(),
            resume=resume,
            memory_limit=self.settings.memory_budget,
        )
        try:
            process, stop_event, reason = start_worker(spec)
        except Exception as error:
            LOG.exception("the worker of run %s did not start", run_id)
            text = f"the worker did not start: {type(error).__name__}"
            self._write(lambda: self.log.set_status(run_id, "failed", error=text))
            raise
        self._workers[run_id] = Worker(run_id, process, stop_event, reason)

    def resume(self, run_id: int) -> None:
        """Continue an ``interrupted``, ``failed`` or ``stopped`` run from its newest checkpoint
        in the same row: what it logged after that checkpoint is dropped (it is logged again).

        :class:`RunNotResumable` (409) for a run in another state, a study's run or one without
        a checkpoint; :class:`RunLimitReached` beyond the budget."""
        from qlap.checkpoint import latest_checkpoint

        with self._lock:
            self.reap()
            run = runlog.get_run(self.log.db, run_id)
            if run_id in self._unsettled:
                raise DatabaseUnwritable(self.write_error or "its failure is not written yet")
            if run["study_id"] is not None:
                raise RunNotResumable(
                    f"run {run_id} is an agent of study {run['study_id']}; resume the study"
                )
            if run["status"] not in RESUMABLE_STATUSES:
                raise RunNotResumable(
                    f"run {run_id} is {run['status']}; only an interrupted, "
                    "failed or stopped run can be resumed"
                )
            folder = self.checkpoint_dir(run_id)
            latest = latest_checkpoint(folder) if folder.is_dir() else None
            if latest is None:
                raise RunNotResumable(f"run {run_id} has no checkpoint to resume from")
            step = int(latest.name.split("-")[-1])
            config = RunConfig.from_dict(run["config"])
            if step >= config.steps:
                raise RunNotResumable(f"run {run_id} has spent its {config.steps} steps")
            check_budget(config, self.settings.memory_budget, self.settings.log_every)
            self._make_room(1)
            self._write(lambda: self._rewind(run_id, step, str(latest)))
            self._spawn(run_id, config, resume=True)

    def _rewind(self, run_id: int, step: int, checkpoint: str) -> None:
        with self.log.db.atomic():
            for table in ("metrics", "evaluations", "landmark_changes", "action_changes"):
                self.log.db.execute(
                    f"delete from {table} where run_id = ? and step > ?", [run_id, step]
                )
            self.log.db.execute(
                "delete from structures where run_id = ? and step > ?", [run_id, step]
            )
            self.log.db.table("runs").update(
                run_id,
                {
                    "status": "created",
                    "step": step,
                    "checkpoint": checkpoint,
                    "error": None,
                    "finished_at": None,
                    "pid": None,
                    "viser_port": None,
                },
            )

    # --- stopping ----------------------------------------------------------------------

    def stop(self, run_id: int, wait: float = STOP_WAIT) -> bool:
        """Ask a run to stop; True when it has stopped within ``wait`` seconds.

        The row says ``stopping`` at once.  A worker stops by itself at its next look at the
        stop event (every 0.1 s, evaluations included) and writes a final checkpoint; one still
        starting or stepping after :data:`STOP_GRACE` (a long allocation or learning step) is
        killed and its run ``stopped`` with a note (it resumes from its last checkpoint); one
        finishing gets ``stop_timeout`` seconds before it is terminated (and marked ``failed``)
        by a background thread.  A run whose recorded process is gone (a worker of an earlier
        server) is marked ``interrupted``.
        """
        with self._lock:
            worker = self._workers.get(run_id)
            if run_id in self._unsettled:
                raise DatabaseUnwritable(self.write_error or "its failure is not written yet")
            run = runlog.get_run(self.log.db, run_id)
            if run["status"] not in ACTIVE_STATUSES:
                raise RunNotActive(run_id, run["status"])
            if worker is None:
                if run_owner_gone(run):
                    self._write(
                        lambda: runlog.end_active_run(
                            self.log.db, run_id, "interrupted", OWNER_GONE
                        )
                    )
                    return True
                raise RunNotOwned(run_id, run["study_id"])
            first_request = not worker.stop_event.is_set()
            worker.stop_event.set()
            if first_request:
                try:
                    self._write(lambda: self._mark_stopping(run_id))
                except DatabaseUnwritable:
                    pass  # the worker stops all the same; its last write says how it ended
        worker.process.join(min(wait, STOP_GRACE))
        if worker.process.is_alive() and worker_phase(worker.process) != FINISHING:
            self._kill_stopping(worker)
        worker.process.join(max(0.0, wait - STOP_GRACE))
        if not worker.process.is_alive():
            self.reap()
            return True
        if first_request:
            threading.Thread(
                target=self._join,
                args=(worker, self.settings.stop_timeout),
                name=f"qlap-stop-{run_id}",
                daemon=True,
            ).start()
        return False

    def _kill_stopping(self, worker: Worker) -> None:
        """End a worker that did not stop within :data:`STOP_GRACE` (not finishing): its run is
        ``stopped`` with a note and resumes from its last checkpoint."""
        number = worker_phase(worker.process)
        phase = "starting" if number is None else PHASES.get(number, "starting")
        worker.process.kill()
        worker.process.join(2.0)
        note = (
            f"stopped while {phase}: it did not stop within {STOP_GRACE:g} s, so it was "
            "ended; it resumes from its last checkpoint"
        )
        with self._lock:
            if self._workers.get(worker.run_id) is worker and not worker.process.is_alive():
                del self._workers[worker.run_id]
                try:
                    self._write(
                        lambda: runlog.end_active_run(self.log.db, worker.run_id, "stopped", note)
                    )
                except DatabaseUnwritable:
                    self._unsettled[worker.run_id] = note

    def set_pace(self, run_id: int, pace: float | None) -> None:
        """Cap a going run's steps per second (None: unlimited); its worker reads it within a
        second (:mod:`app.runs.pace`).  :class:`RunNotActive` for a run that is not going,
        :class:`RunOfStudy` for a study's agent."""
        with self._lock:
            run = runlog.get_run(self.log.db, run_id)
            if run["status"] not in ACTIVE_STATUSES:
                raise RunNotActive(run_id, run["status"])
            if run["study_id"] is not None:  # a study's agents run at full speed
                raise RunOfStudy(run_id, run["study_id"])
            self._write(lambda: self.log.update_run(run_id, pace=check_pace(pace)))

    def _mark_stopping(self, run_id: int) -> None:
        with self.log.db.atomic():
            self.log.db.execute(
                "update runs set status = 'stopping' where id = ? and status in "
                "('created', 'running')",
                [run_id],
            )

    def _join(self, worker: Worker, timeout: float) -> None:
        worker.process.join(timeout)
        if worker.process.is_alive():
            worker.ended_by = (
                f"it did not stop within {timeout:g} s (QLAP_STOP_TIMEOUT) and was terminated"
            )
            worker.process.terminate()
            worker.process.join(2.0)
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join(2.0)
        self.reap()

    def delete(self, run_id: int) -> None:
        """Remove a run that is not going, with everything it logged and its checkpoints."""
        with self._lock:
            self.reap()
            run = runlog.get_run(self.log.db, run_id)
            elsewhere = owner_alive(run["pid"], run.get("pid_started"))
            if run_id in self._workers or (run["status"] in ACTIVE_STATUSES and elsewhere):
                raise RunStillActive(run_id, run["status"])
            if run["study_id"] is not None:
                raise RunOfStudy(run_id, run["study_id"])
            self._write(lambda: runlog.delete_run(self.log.db, run_id))
            self._unsettled.pop(run_id, None)
            shutil.rmtree(self.checkpoint_dir(run_id), ignore_errors=True)

    def checkpoint_dir(self, run_id: int) -> Path:
        """Where this app's worker for ``run_id`` writes its checkpoints."""
        return self.settings.checkpoint_root / f"run-{run_id}"

    def shutdown(self, timeout: float | None = None) -> None:
        """Stop every worker (stop event; one not finishing after :data:`STOP_GRACE` is killed,
        one finishing is terminated after ``timeout``) and the reaper; no orphans."""
        self._closing.set()
        with self._lock:
            workers = list(self._workers.values())
        for worker in workers:
            worker.stop_event.set()
        grace = time.monotonic() + STOP_GRACE
        for worker in workers:
            worker.process.join(max(0.0, grace - time.monotonic()))
        for worker in workers:
            if worker.process.is_alive() and worker_phase(worker.process) != FINISHING:
                self._kill_stopping(worker)
        deadline = time.monotonic() + (self.settings.stop_timeout if timeout is None else timeout)
        for worker in workers:
            self._join(worker, max(0.0, deadline - time.monotonic()))
        self._reaper.join(2.0)
        # under the lock: a stop thread still reaping (``_join``) must not query a closing log
        with self._lock:
            self._closed = True
            self.log.close()

    # --- reaping -----------------------------------------------------------------------

    def reap(self) -> list[int]:
        """Forget workers that exited; mark ``failed`` those that died without saying why (with
        the reason the worker left, else its exit code).  A failed write keeps the run
        *unsettled*: it is written at the next reap that can write."""
        with self._lock:
            if self._closed:
                return []
            gone = [w for w in self._workers.values() if not w.process.is_alive()]
            for worker in gone:
                del self._workers[worker.run_id]
                code = worker.process.exitcode
                self._unsettled[worker.run_id] = (
                    failure_reason(worker.reason)
                    or worker.ended_by
                    or f"the worker process died (exit code {code})"
                )
            self._settle()
            return [w.run_id for w in gone]

    def unsettled(self, run_id: int) -> str | None:
        """The failure reason of a run whose worker died but whose row is not written yet."""
        with self._lock:
            return self._unsettled.get(run_id)

    def _settle(self) -> None:
        for run_id, reason in list(self._unsettled.items()):
            try:
                run = runlog.get_run(self.log.db, run_id)
                if run["status"] in ACTIVE_STATUSES:
                    self._write(
                        functools.partial(self.log.set_status, run_id, "failed", error=reason)
                    )
            except RunNotFound:
                pass
            except DatabaseUnwritable:
                return  # later, in this order
            except WRITE_ERRORS as error:  # a read failed too
                self._failed_write(error)
                return
            del self._unsettled[run_id]

    def check_writable(self) -> None:
        """Try one small write when the last one failed, so :attr:`write_error` clears once the
        log can be written again."""
        if self.write_error is None:
            return
        with self._lock:
            if self._closed:
                return
            try:
                self._write(self._probe)
            except DatabaseUnwritable:
                pass

    def _probe(self) -> None:
        db = self.log.db
        with db.atomic():
            version = db.execute("pragma user_version").fetchone()[0]
            db.execute(f"pragma user_version = {int(version)}")

    def _reap_forever(self) -> None:
        while not self._closing.wait(REAP_EVERY):
            try:
                self.reap()
                self.check_writable()
            except Exception:  # the reaper must outlive anything one look raises
                LOG.exception("the reaper's look at the workers failed; it goes on")
