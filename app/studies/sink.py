"""One writer: a study's agents send their log to the driver, which alone writes SQLite.

SQLite's WAL mode needs every writer on one host and warns against network filesystems, so an
agent — in a local worker process or on any node of a Ray cluster — never opens the log (it is
not even told where it is). It logs through a :class:`LogClient`, which batches the calls of
:class:`app.db.RunLog` it makes and puts them on a channel: a ``multiprocessing`` queue for the
process pool, a ``ray.util.queue.Queue`` on Ray. The driver drains the channel every fraction
of a second (:meth:`Sink.drain`) and applies the calls to its own ``RunLog``, in order.

Two calls are the sink's own: ``checkpoint`` (the agent saved one: once the rows before it are
written, the driver acknowledges it in the checkpoint store, :mod:`app.studies.store`) and
``end`` (the agent's last message: the driver waits for it before it calls the study done).
"""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Callable
from typing import Any

from app.runs.processes import process_start

LOGGED = frozenset(
    {
        "update_run",
        "set_status",
        "log_metrics",
        "log_evaluation",
        "log_scene",
        "forget_scene",
        "forget_after",
        "log_landmark_change",
        "log_action_change",
        "log_structure",
    }
)
"""The :class:`app.db.RunLog` methods an agent may call through the sink."""
FLUSH_AT = ("update_run", "set_status", "log_evaluation", "forget_after", "checkpoint", "end")
"""Calls after which the batch goes out at once (the log's own flush points)."""
MAX_BATCH = 256


class LogClient:
    """What an agent logs with: the calls of ``RunLog`` it makes, sent to the driver in batches.

    ``channel`` needs only ``put(batch)``."""

    def __init__(self, channel: Any):
        self._channel = channel
        self._batch: list[tuple[str, tuple, dict]] = []

    def __getattr__(self, name: str) -> Callable[..., None]:
        if name not in LOGGED:
            raise AttributeError(f"an agent's log has no {name!r}")

        def call(*args: Any, **kwargs: Any) -> None:
            self._send(name, args, kwargs)

        return call

    def checkpoint(self, run_id: int, step: int) -> None:
        """The agent saved (and pushed) its checkpoint of ``step``."""
        self._send("checkpoint", (run_id, step), {})

    def end(self, outcome: dict) -> None:
        """The agent's last message: its outcome."""
        self._send("end", (outcome,), {})

    def _send(self, name: str, args: tuple, kwargs: dict) -> None:
        self._batch.append((name, args, kwargs))
        if name in FLUSH_AT or len(self._batch) >= MAX_BATCH:
            self.flush()

    def flush(self) -> None:
        if self._batch:
            batch, self._batch = self._batch, []
            self._channel.put(batch)

    def close(self) -> None:
        self.flush()


class Sink:
    """The driver's end: applies the agents' calls to ``log`` (an ``app.db.RunLog``)."""

    def __init__(
        self,
        log: Any,
        channel: Any,
        store: Any,
        keep_checkpoints: int = 1,
        local_pids: bool = True,
    ):
        self.log = log
        self.channel = channel
        self.store = store
        self.keep = keep_checkpoints
        self.local_pids = local_pids
        """Whether the agents' pids are this machine's (a process pool); on a cluster a run's
        pid is the driver's, the process whose life decides whether it is still going."""
        self.outcomes: dict[int, dict] = {}

    def drain(self) -> int:
        """Apply every batch waiting on the channel; how many there were."""
        count = 0
        while True:
            try:
                batch = self.channel.get_nowait()
            except (queue.Empty, EOFError, OSError):
                break
            except Exception as error:  # ray.util.queue.Empty is no queue.Empty
                if type(error).__name__ == "Empty":
                    break
                raise
            self.apply(batch)
            count += 1
        return count

    def apply(self, batch: list[tuple[str, tuple, dict]]) -> None:
        for name, args, kwargs in batch:
            if name == "checkpoint":
                run_id, step = args
                self.log.flush()  # every row before the checkpoint is written
                self.store.acknowledge(run_id, step, self.keep)
                self.log.update_run(run_id, checkpoint=f"{self.store.run_path(run_id)}#{step}")
            elif name == "end":
                outcome = args[0]
                self.log.flush()
                self.outcomes[outcome["run_id"]] = outcome
            elif name in LOGGED:
                if name == "update_run" and "pid" in kwargs and not self.local_pids:
                    kwargs = {**kwargs, "pid": os.getpid(), "pid_started": process_start()}
                getattr(self.log, name)(*args, **kwargs)

    def wait_for(self, run_ids: set[int], timeout: float = 60.0) -> None:
        """Drain until every run in ``run_ids`` has sent its ``end`` (or ``timeout`` passed)."""
        deadline = time.monotonic() + timeout
        while not run_ids <= set(self.outcomes) and time.monotonic() < deadline:
            if not self.drain():
                time.sleep(0.05)
        self.log.flush()
