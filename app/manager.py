"""The run manager: owns the worker processes of one app (DESIGN.md, "Runs").

It creates the run row, spawns the worker, stops it (stop event, then terminate after
``stop_timeout``), reaps workers that die (``failed`` with their exit code when they could not
log it themselves), enforces the concurrent-run limit and, on start, marks runs left ``running``
by a dead process ``interrupted``.  :meth:`RunManager.shutdown` stops every worker and leaves
no orphans.  Routers call it; they never touch processes.
"""

from __future__ import annotations

import os
import shutil
import threading
import time
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from multiprocessing.synchronize import Event
from pathlib import Path

from app import db as runlog
from app.db import ACTIVE_STATUSES, RunLog, RunNotFound
from app.processes import pid_alive
from app.runloop import RunConfig
from app.settings import Settings
from app.worker import WorkerSpec, start_worker

REAP_EVERY = 0.5
"""Seconds between looks at the workers for ones that died."""
STOP_WAIT = 2.0
"""Seconds a stop request waits for the worker before answering that it is still stopping."""


class RunLimitReached(RuntimeError):
    """As many runs are going as the settings allow (``QLAP_MAX_RUNS``)."""

    def __init__(self, limit: int):
        super().__init__(f"{limit} run(s) already going, the most allowed (QLAP_MAX_RUNS)")
        self.limit = limit


class RunNotActive(RuntimeError):
    """The run is not going, so it cannot be stopped."""

    def __init__(self, run_id: int, status: str):
        super().__init__(f"run {run_id} is {status}, not running")
        self.run_id = run_id
        self.status = status


class RunNotOwned(RuntimeError):
    """The run is going in a process this server did not start (a study's)."""

    def __init__(self, run_id: int, study_id: int | None):
        where = f"study {study_id}" if study_id is not None else "another process"
        super().__init__(f"run {run_id} is running in {where}, not in this server; stop it there")
        self.run_id = run_id


class RunStillActive(RuntimeError):
    """The run is going; stop it before deleting it."""

    def __init__(self, run_id: int, status: str):
        super().__init__(f"run {run_id} is {status}; stop it before deleting it")
        self.run_id = run_id
        self.status = status


@dataclass
class Worker:
    """One spawned worker and its stop event."""

    run_id: int
    process: BaseProcess
    stop_event: Event


class RunManager:
    """Starts, stops and watches the runs of one app."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.log = RunLog(settings.db_path)
        self.interrupted = runlog.mark_interrupted(self.log.db, pid_alive)
        self._workers: dict[int, Worker] = {}
        self._lock = threading.RLock()
        self._closing = threading.Event()
        self._closed = False  # the log is closed (under the lock): background threads stop
        self._reaper = threading.Thread(target=self._reap_forever, name="qlap-reaper",
                                        daemon=True)
        self._reaper.start()

    # --- starting ----------------------------------------------------------------------

    def start(self, config: RunConfig, name: str | None = None, study_id: int | None = None,
              condition: str | None = None) -> int:
        """Create a run and spawn its worker.

        :class:`app.runloop.RunConfigError` for a bad config, :class:`RunLimitReached` beyond
        the concurrent-run limit.
        """
        config.validate()
        with self._lock:
            self.reap()
            if len(self._workers) >= self.settings.max_runs:
                raise RunLimitReached(self.settings.max_runs)
            run_id = self.log.create_run(config.to_dict(), name=name, study_id=study_id,
                                         condition=condition, steps=config.steps)
            spec = WorkerSpec(
                run_id=run_id, db_path=str(self.settings.db_path), config=config,
                checkpoint_dir=str(self.checkpoint_dir(run_id)),
                log_every=self.settings.log_every, view=self.settings.view,
                view_fps=self.settings.view_fps, parent_pid=os.getpid(),
            )
            try:
                process, stop_event = start_worker(spec)
            except Exception as error:
                self.log.set_status(run_id, "failed", error=f"the worker did not start: {error}")
                raise
            self._workers[run_id] = Worker(run_id, process, stop_event)
            return run_id

    def active(self) -> list[int]:
        """Ids of the runs whose workers are alive."""
        with self._lock:
            return sorted(self._workers)

    # --- stopping ----------------------------------------------------------------------

    def stop(self, run_id: int, wait: float = STOP_WAIT) -> bool:
        """Ask a run to stop; True when it has stopped within ``wait`` seconds.

        A worker in the middle of an evaluation finishes it first; one still going after
        ``stop_timeout`` seconds is terminated (and marked ``failed``) by a background thread.
        """
        with self._lock:
            worker = self._workers.get(run_id)
            run = runlog.get_run(self.log.db, run_id)
            if run["status"] not in ACTIVE_STATUSES:
                raise RunNotActive(run_id, run["status"])
            if worker is None:
                raise RunNotOwned(run_id, run["study_id"])
            first_request = not worker.stop_event.is_set()
            worker.stop_event.set()
        worker.process.join(wait)
        if not worker.process.is_alive():
            self.reap()
            return True
        if first_request:
            threading.Thread(target=self._join, args=(worker, self.settings.stop_timeout),
                             name=f"qlap-stop-{run_id}", daemon=True).start()
        return False

    def _join(self, worker: Worker, timeout: float) -> None:
        worker.process.join(timeout)
        if worker.process.is_alive():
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
            elsewhere = run["pid"] is not None and pid_alive(run["pid"])
            if run_id in self._workers or (run["status"] in ACTIVE_STATUSES and elsewhere):
                raise RunStillActive(run_id, run["status"])
            runlog.delete_run(self.log.db, run_id)
            shutil.rmtree(self.checkpoint_dir(run_id), ignore_errors=True)

    def checkpoint_dir(self, run_id: int) -> Path:
        """Where this app's worker for ``run_id`` writes its checkpoints."""
        return self.settings.checkpoint_root / f"run-{run_id}"

    def shutdown(self, timeout: float | None = None) -> None:
        """Stop every worker (stop event, then terminate) and the reaper; no orphans."""
        self._closing.set()
        with self._lock:
            workers = list(self._workers.values())
        for worker in workers:
            worker.stop_event.set()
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
        """Forget workers that exited; mark ``failed`` those that died without saying why."""
        with self._lock:
            if self._closed:
                return []
            gone = [w for w in self._workers.values() if not w.process.is_alive()]
            for worker in gone:
                del self._workers[worker.run_id]
                self._settle(worker)
            return [w.run_id for w in gone]

    def _settle(self, worker: Worker) -> None:
        try:
            run = runlog.get_run(self.log.db, worker.run_id)
        except RunNotFound:
            return
        if run["status"] in ACTIVE_STATUSES:
            code = worker.process.exitcode
            self.log.set_status(worker.run_id, "failed",
                                error=f"the worker process died (exit code {code})")

    def _reap_forever(self) -> None:
        while not self._closing.wait(REAP_EVERY):
            self.reap()

