"""Facts about operating-system processes shared by the run manager and the experiment.

A process is known by its pid *and* its start time (:func:`process_start`), because a pid is
reused: after a crash, a run's recorded pid may belong to any later process.  Rows of the log
keep both (``runs.pid_started``, ``studies.pid_started``), and :func:`owner_alive` says a run's
process still lives only when the pid's process started when the recorded one did.
"""

from __future__ import annotations

import os
import time
from functools import cache

QLAP_MARKS = ("qlap", "app.cli", "multiprocessing")
"""What the command line of one of this project's processes holds (a row written before start
times were kept is judged by it)."""


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (and is not a zombie we could reap)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):
        return False
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


@cache
def _boot_id() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id") as handle:
            return handle.read().strip()
    except OSError:
        return "unknown-boot"


def process_start(pid: int | None = None) -> str | None:
    """``"<boot id>:<start time in clock ticks>"`` of process ``pid`` (default this one), the
    same for the process's whole life and different for any later process given its pid;
    ``None`` when there is no such process (or no ``/proc`` to read it from)."""
    pid = os.getpid() if pid is None else pid
    try:
        with open(f"/proc/{int(pid)}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[-1].split()
    except (OSError, ValueError, OverflowError):
        return None
    # after the name: state is field 3 of stat(5), starttime field 22
    return f"{_boot_id()}:{fields[19]}" if len(fields) > 19 else None


def owner_alive(pid: int | None, started: str | None) -> bool:
    """Whether the process recorded as (``pid``, ``started``) still runs.  A row without a
    start time (written by an older version) counts only while its pid runs one of this
    project's processes."""
    if pid is None or not pid_alive(pid):
        return False
    now = process_start(pid)
    if started is not None:
        return now is None or now == started  # no /proc: the pid alone
    return now is None or _looks_like_qlap(pid)


def _looks_like_qlap(pid: int) -> bool:
    try:
        with open(f"/proc/{int(pid)}/cmdline", "rb") as handle:
            command = handle.read().decode("utf-8", "replace")
    except OSError:
        return True
    return any(mark in command for mark in QLAP_MARKS)


def run_owner_gone(run: dict, grace: float = 60.0) -> bool:
    """Whether the process recorded in an active run's row is gone: its pid names no process,
    or a later one; or a row of a server's own run (no study) has no pid ``grace`` seconds
    after it was made."""
    if run["pid"] is None:
        return run["study_id"] is None and time.time() - run["created_at"] > grace
    return not owner_alive(run["pid"], run.get("pid_started"))
