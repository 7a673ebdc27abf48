"""A run's memory: its budget, an estimate from its parameters, the OS limit of its worker
(docs/design.md, *Security and reliability*).

Every run may use at most ``QLAP_RUN_MEMORY`` bytes (default: a quarter of the machine's
memory).  Before a run starts (or resumes), :func:`check_budget` estimates from its config what
it will hold at most (:func:`estimate`: the history buffer, the DBNs' sample buffers and
candidate counts, the open soon-windows and trials, the scene record's buffer) and refuses a
run over the budget with :class:`MemoryBudgetExceeded` (HTTP 422, naming the field that costs
most and the largest value of it that fits).  The estimate counts what the agent copies: an
evaluation runs on a frozen deep copy of the model, learning steps read the history in time
order (a copy), and a checkpoint writes its arrays.

The estimate is a model, so the worker also runs under an OS limit of the budget
(:func:`limit_memory`, ``RLIMIT_AS``, counted from what the worker has mapped when it starts):
an allocation past it fails at once with a ``MemoryError``, which fails that run only
(``failed``, with the reason), never the machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.runs.loop import RunConfig, RunConfigError
from app.settings import BUDGET_SHARE, machine_memory, parse_size  # noqa: F401

BASE_BYTES = 300 * 2**20
"""What a worker holds before its agent learns anything: Python, numpy, PyBullet and two
worlds, SQLite (measured about 130 MiB resident and 240 MiB of address space)."""
HISTORY_ROW_BYTES = 16 * 8 + 2
"""One history row: up to 16 readings as float64 and two flags."""
HISTORY_COPIES = 5
"""The buffer, the evaluation's frozen copy, a learning step's in-order copy, a checkpoint's,
and a learning step's replay table (value indices as int16 and the readings, from which new
DBNs are counted, docs/algorithm.md §3)."""
MAX_DBNS = 2000
"""DBNs an agent holds besides those of :data:`DBNS_PER_STEP`, for the estimate (the deletion
rules of docs/algorithm.md §7 bound them: 1 073–1 725 at 150 000 steps in 5 seeds of
``qlap ladder``)."""
DBNS_PER_STEP = 0.01
"""DBNs made per step that live until ``dbn_plan_deadline`` unless they become plans (§7):
with the deadline past the run's steps, none is deleted for it."""
DBN_FIXED_BYTES = 20 * 2**10
"""One DBN without its samples: its counts, tables and trials."""
SAMPLE_ROW_BYTES = 16 * 4 + 32 * 2 + 8
"""One buffered trial of a DBN: up to 16 readings as float32, up to 32 value indices as int16,
its label and candidate row."""
DBN_COPIES = 3
"""The agent's DBNs, the evaluation's frozen copy, a checkpoint's arrays."""
CONTEXT_VALUES = 4
"""Qualitative values per context variable, for the estimate of the candidate-count rows."""
CANDIDATE_ROW_BYTES = 16 * 8 * 2 * 4
"""One candidate-count row of a DBN: variables × values × (trials, successes), int32."""
WINDOW_STEP_BYTES = 4 * 2**10
"""Per step of an open soon-window or trial wait: its occurrences and what followed them."""
LEAD_OCCURRENCES = 2000
"""Occurrences of one event in the history whose lead rows a learning step gathers at once."""
ACTION_SLOTS = 1000
"""Actions whose IAC outcomes are kept, for the estimate."""
SCENE_STEP_BYTES = 64
"""One recorded step of the scene, buffered until the next log interval."""


class MemoryBudgetExceeded(RunConfigError):
    """A run whose estimated memory is over the budget (HTTP 422, naming the field)."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field


def default_budget() -> int:
    """A quarter of the machine's memory."""
    return machine_memory() // BUDGET_SHARE


def format_size(size: float) -> str:
    """Bytes as ``1.5 GiB``, ``300 MiB``."""
    for unit, name in ((2**40, "TiB"), (2**30, "GiB"), (2**20, "MiB"), (2**10, "KiB")):
        if size >= unit:
            return f"{size / unit:.3g} {name}"
    return f"{int(size)} B"


@dataclass(frozen=True)
class Term:
    """One part of the estimate: the field that sizes it, bytes per unit of it, its units."""

    field: str
    per_unit: float
    units: float
    cap: float | None = None
    """The most units that can be held whatever the field (e.g. a window past the run's steps)."""

    @property
    def bytes(self) -> float:
        units = self.units if self.cap is None else min(self.units, self.cap)
        return self.per_unit * units


def terms(config: RunConfig, log_every: int = 500) -> list[Term]:
    """What a run of ``config`` holds at most, part by part (see the module's docstring)."""
    p = config.params
    steps = max(config.steps, 1)
    context_rows = float(CONTEXT_VALUES) ** min(p.max_context_size, 64)
    return [
        # allocated whole when the agent (or a DBN) is made, whatever the run's steps
        Term("params.history_steps", HISTORY_ROW_BYTES * HISTORY_COPIES, p.history_steps),
        Term(
            "params.landmark_samples", MAX_DBNS * SAMPLE_ROW_BYTES * DBN_COPIES, p.landmark_samples
        ),
        # the DBNs made while they may live without becoming plans
        Term(
            "params.dbn_plan_deadline",
            DBNS_PER_STEP * (DBN_FIXED_BYTES + p.landmark_samples * SAMPLE_ROW_BYTES) * DBN_COPIES,
            p.dbn_plan_deadline,
            steps,
        ),
        # an event landmark's candidate rows: this many rows before each occurrence (§5)
        Term(
            "params.event_landmark_lead",
            LEAD_OCCURRENCES * 8 * 2,
            p.event_landmark_lead + 1,
            p.history_steps,
        ),
        # grow with the steps run
        Term("params.max_context_size", MAX_DBNS * CANDIDATE_ROW_BYTES * 2, context_rows, steps),
        Term("params.soon_window", WINDOW_STEP_BYTES, p.soon_window, steps),
        Term("params.max_wait", WINDOW_STEP_BYTES, p.max_wait, steps),
        Term("params.iac_window", 2 * 8 * ACTION_SLOTS * 2, p.iac_window, steps),
        Term("QLAP_LOG_EVERY", SCENE_STEP_BYTES, max(log_every, 20), steps),
    ]


def estimate(config: RunConfig, log_every: int = 500) -> int:
    """Bytes a run of ``config`` holds at most, by :func:`terms`, with the worker's base."""
    return int(BASE_BYTES + sum(term.bytes for term in terms(config, log_every)))


def check_budget(config: RunConfig, budget: int, log_every: int = 500) -> int:
    """The run's estimate, or :class:`MemoryBudgetExceeded` naming the field that costs most
    when it is over ``budget``, with the largest value of that field that would fit."""
    parts = terms(config, log_every)
    total = BASE_BYTES + sum(term.bytes for term in parts)
    if total <= budget:
        return int(total)
    # the costliest part whose field was changed (a default is rarely the culprit)
    changed = [t for t in parts if _changed(config, t.field, log_every)]
    worst = max(changed or parts, key=lambda term: term.bytes)
    room = budget - (total - worst.bytes)
    value = log_every if worst.field == "QLAP_LOG_EVERY" else _value(config, worst.field)
    if worst.field == "params.max_context_size":
        fits = 0
        while CONTEXT_VALUES ** (fits + 1) * worst.per_unit <= room:
            fits += 1
    else:
        fits = int(room // worst.per_unit) if room > 0 else 0
    hint = f"at most about {fits} fits" if fits >= 1 else "no value of it fits with the rest"
    raise MemoryBudgetExceeded(
        worst.field,
        f"{worst.field.removeprefix('params.')} = {value} makes this run need about "
        f"{format_size(total)} of memory, over the {format_size(budget)} a run may use "
        f"(QLAP_RUN_MEMORY); {hint}",
    )


def _changed(config: RunConfig, field: str, log_every: int) -> bool:
    if field == "QLAP_LOG_EVERY":
        return log_every != 500
    return _value(config, field) != _value(RunConfig(), field)


def _value(config: RunConfig, field: str) -> Any:
    if field.startswith("params."):
        return getattr(config.params, field.removeprefix("params."))
    return getattr(config, field, None)


def limit_memory(budget: int | None) -> None:
    """Let this process map at most ``budget`` bytes more than it has mapped now (libraries,
    thread stacks and numpy's own reservations, mostly never touched: on a machine of many
    cores they alone can pass a small budget), no-op for None or where the OS has no such
    limit: an allocation past it raises ``MemoryError``."""
    if not budget:
        return
    try:
        import resource
    except ImportError:  # not a POSIX system
        return
    limit = budget + _mapped_now()
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    soft = limit if hard == resource.RLIM_INFINITY else min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _mapped_now() -> int:
    """This process's address space in bytes (``VmSize``), 0 where it cannot be read."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0


def memory_error_reason(error: BaseException, budget: int | None) -> str:
    """What a worker's ``MemoryError`` means, for the run's ``error``."""
    text = f"{type(error).__name__}: {error}".replace("\n", " ")[:400]
    if budget:
        text += (
            f" (over the run's memory limit of {format_size(budget)}, QLAP_RUN_MEMORY; "
            "lower the parameters that size its buffers)"
        )
    return text
