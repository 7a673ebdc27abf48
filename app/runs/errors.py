"""What the run manager refuses, each a named error the API maps to its status (app/main.py)."""

from __future__ import annotations


class RunLimitReached(RuntimeError):
    """The process budget (``QLAP_MAX_RUNS``) has no room: runs and studies share it."""

    def __init__(self, limit: int, used: int | None = None, wanted: int = 1, studies: bool = False):
        if not studies and wanted == 1:
            text = f"{limit} run(s) already going, the most allowed (QLAP_MAX_RUNS)"
        else:
            text = (
                f"{used} of the {limit} processes allowed (QLAP_MAX_RUNS) are in use by runs "
                f"and studies; this needs {wanted}"
            )
        super().__init__(text)
        self.limit = limit


class DatabaseUnwritable(RuntimeError):
    """The log cannot be written now (HTTP 503), with SQLite's reason."""

    def __init__(self, reason: str):
        super().__init__(f"the run log cannot be written: {reason}")
        self.reason = reason


class RunNotResumable(RuntimeError):
    """The run cannot be continued (wrong state, a study's run, no checkpoint)."""


class RunOfStudy(RuntimeError):
    """A study's run: it goes (and is deleted) with its study."""

    def __init__(self, run_id: int, study_id: int):
        super().__init__(f"run {run_id} is an agent of study {study_id}; it goes with its study")
        self.run_id = run_id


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
