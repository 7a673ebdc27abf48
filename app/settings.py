"""Settings of the application, read from environment variables (docs/design.md).

| variable | default | meaning |
|---|---|---|
| ``QLAP_DB`` | ``./data/qlap.db`` | the SQLite log every run writes to |
| ``QLAP_DATA`` | folder of ``QLAP_DB`` | checkpoints: ``checkpoints/<db name>/run-<id>/`` |
| ``QLAP_MAX_RUNS`` | ``os.cpu_count()`` | most runs going at once (more → HTTP 429) |
| ``QLAP_LOG_EVERY`` | ``500`` | steps between metrics rows |
| ``QLAP_STOP_TIMEOUT`` | ``60`` | seconds a stopping worker gets before it is terminated |
| ``QLAP_MAX_STREAMS`` | ``32`` | most live-update streams open at once (more → HTTP 429) |
| ``QLAP_TOKEN`` | none | when set, every ``/api`` request needs it (``Authorization:
  Bearer``, or the cookie the dashboard gets from ``/?token=…``) |
| ``QLAP_ALLOWED_HOSTS`` | none | comma-separated host names accepted in ``Host`` besides the
  loopback names (``*`` accepts any) |
| ``QLAP_RUN_MEMORY`` | a quarter of the machine's memory | most memory one run may use
  (``4G``, ``512M``, bytes): a run estimated over it is refused (422), its worker is limited
  to it |
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

MIN_RUN_MEMORY = 512 * 2**20
"""The smallest run memory budget accepted: a worker holds about 300 MiB before it learns."""
BUDGET_SHARE = 4
"""A run's default memory budget is the machine's memory divided by this."""
_SIZE = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]?)(i?b?)\s*", re.IGNORECASE)
_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def machine_memory() -> int:
    """The machine's physical memory in bytes."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def parse_size(text: str) -> int:
    """``"4G"``, ``"512M"``, ``"1.5GiB"``, ``"1000000"`` → bytes (binary units);
    ``ValueError`` otherwise."""
    match = _SIZE.fullmatch(text)
    if match is None:
        raise ValueError(f"not a size like 4G, 512M or 1000000: {text!r}")
    return int(float(match.group(1)) * _UNITS[match.group(2).lower()])


class SettingsError(ValueError):
    """An environment variable holds a value that cannot be used."""


@dataclass(frozen=True)
class Settings:
    """Everything the app and its workers are configured by."""

    db_path: Path = Path("data/qlap.db")
    """The SQLite log (``QLAP_DB``)."""
    data_dir: Path = Path("data")
    """Folder for checkpoints (``QLAP_DATA``)."""
    max_runs: int = os.cpu_count() or 1
    """Most runs going at once (``QLAP_MAX_RUNS``)."""
    log_every: int = 500
    """Steps between metrics rows (``QLAP_LOG_EVERY``)."""
    stop_timeout: float = 60.0
    """Seconds a stopping worker gets before it is terminated (``QLAP_STOP_TIMEOUT``)."""
    max_streams: int = 32
    """Most live-update streams open at once (``QLAP_MAX_STREAMS``)."""
    token: str | None = None
    """When set, the secret every ``/api`` request must carry (``QLAP_TOKEN``)."""
    allowed_hosts: tuple[str, ...] = ()
    """Host names accepted besides the loopback ones (``QLAP_ALLOWED_HOSTS``; ``*``: any)."""
    run_memory: int | None = None
    """Most bytes one run may use (``QLAP_RUN_MEMORY``; None: a quarter of the machine's)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "db_path", Path(self.db_path))
        object.__setattr__(self, "data_dir", Path(self.data_dir))
        object.__setattr__(
            self, "allowed_hosts", tuple(h.strip().lower() for h in self.allowed_hosts if h.strip())
        )
        object.__setattr__(self, "token", self.token or None)

    @property
    def memory_budget(self) -> int:
        """Most bytes one run may use: ``run_memory``, else a quarter of the machine's memory
        (at least 2 GiB where the machine has 4 GiB or more, so a small machine still runs the
        defaults, estimated at 1.26 GiB); app/runs/memory.py estimates a run's need against it
        and limits its worker to it."""
        if self.run_memory:
            return self.run_memory
        total = machine_memory()
        return max(total // BUDGET_SHARE, min(total // 2, 2 * 2**30))

    @property
    def checkpoint_root(self) -> Path:
        """Folder under which each run keeps its checkpoints: one per database, because run ids
        are only unique within a database (two logs in one data folder must not resume from
        each other's checkpoints)."""
        return self.data_dir / "checkpoints" / self.db_path.stem

    def with_db(self, path: str | Path) -> Settings:
        """A copy using the database at ``path`` (checkpoints beside it)."""
        path = Path(path)
        return replace(self, db_path=path, data_dir=path.parent)

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Settings:
        """Read the settings from ``environ`` (default ``os.environ``)."""
        env = os.environ if environ is None else environ
        db_path = Path(env.get("QLAP_DB", "./data/qlap.db"))
        return cls(
            db_path=db_path,
            data_dir=Path(env.get("QLAP_DATA", str(db_path.parent))),
            max_runs=_positive_int(env, "QLAP_MAX_RUNS", os.cpu_count() or 1),
            log_every=_positive_int(env, "QLAP_LOG_EVERY", 500),
            stop_timeout=float(_positive_int(env, "QLAP_STOP_TIMEOUT", 60)),
            max_streams=_positive_int(env, "QLAP_MAX_STREAMS", 32),
            token=env.get("QLAP_TOKEN") or None,
            allowed_hosts=tuple(env.get("QLAP_ALLOWED_HOSTS", "").split(",")),
            run_memory=_size(env, "QLAP_RUN_MEMORY"),
        )


def _positive_int(env: Mapping[str, str], name: str, default: int) -> int:
    text = env.get(name)
    if text is None or text == "":
        return default
    try:
        value = int(text)
    except ValueError:
        raise SettingsError(f"{name} must be a whole number, not {text!r}") from None
    if value < 1:
        raise SettingsError(f"{name} must be at least 1, not {value}")
    return value


def _size(env: Mapping[str, str], name: str) -> int | None:
    text = env.get(name)
    if text is None or text == "":
        return None
    try:
        value = parse_size(text)
    except ValueError:
        raise SettingsError(
            f"{name} must be a size like 4G, 512M or 1000000, not {text!r}"
        ) from None
    if value < MIN_RUN_MEMORY:
        raise SettingsError(f"{name} must be at least 512M, not {text!r}")
    return value
