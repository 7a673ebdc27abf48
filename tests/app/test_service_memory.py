"""No single run can exhaust the machine (app/runs/memory.py; docs/design.md, *Security and
reliability*): a run whose parameters need more than its memory budget is refused (422 naming
the field) before it starts, its worker runs under an OS limit of the budget so a mistake
fails that run alone, and contradictory parameters are refused alike by the API and the CLI.
"""

from __future__ import annotations

import dataclasses

import pytest

from app.runs.loop import RunConfig
from app.runs.memory import (
    MemoryBudgetExceeded,
    check_budget,
    estimate,
    format_size,
    terms,
)
from app.settings import Settings, SettingsError, parse_size
from qlap.params import Params

GIB = 2**30
MAX_PARAM = 10**9


@pytest.fixture
def budget_client(app_settings):
    """``budget_client(bytes) -> TestClient`` whose runs may use that much memory."""
    from fastapi.testclient import TestClient

    from app.main import create_app

    clients = []

    def make(run_memory: int):
        client = TestClient(create_app(dataclasses.replace(app_settings, run_memory=run_memory)))
        clients.append(client.__enter__())
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


def _start(client, **config) -> dict:
    response = client.post("/api/runs", json=config)
    assert response.status_code == 201, response.text
    return response.json()


def _status(client, run_id: int) -> str:
    return client.get(f"/api/runs/{run_id}").json()["status"]


def test_sizes_and_the_budget_setting():
    assert [parse_size(t) for t in ("4G", "512M", "1.5GiB", "1000000", "2t")] == [
        4 * GIB,
        512 * 2**20,
        GIB * 3 // 2,
        1_000_000,
        2 * 2**40,
    ]
    with pytest.raises(ValueError):
        parse_size("lots")
    assert Settings.from_env({"QLAP_RUN_MEMORY": "3G"}).memory_budget == 3 * GIB
    default = Settings.from_env({}).memory_budget
    import os

    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert default == max(total // 4, min(total // 2, 2 * GIB))
    for bad, message in (
        ("much", "QLAP_RUN_MEMORY must be a size like 4G, 512M or 1000000, not 'much'"),
        ("100M", "QLAP_RUN_MEMORY must be at least 512M, not '100M'"),
    ):
        with pytest.raises(SettingsError) as refused:
            Settings.from_env({"QLAP_RUN_MEMORY": bad})
        assert str(refused.value) == message
    assert format_size(1.5 * GIB) == "1.5 GiB"


def test_the_event_landmark_lead_at_its_largest_is_counted():
    params = Params().with_overrides({"event_landmark_lead": 150_000})  # = history_steps
    with pytest.raises(MemoryBudgetExceeded) as refused:
        check_budget(RunConfig(params=params), 2 * GIB)
    assert refused.value.field == "params.event_landmark_lead"


def test_the_defaults_fit_the_smallest_default_budget():
    # a machine of 4 GiB gives a run 2 GiB (app/settings.py); the defaults need less
    assert estimate(RunConfig()) < 2 * GIB
    assert check_budget(RunConfig(), 2 * GIB) == estimate(RunConfig())
    assert check_budget(RunConfig(steps=100_000_000), 2 * GIB) == estimate(RunConfig())


MEMORY_FIELDS = [
    ("history_steps", {}),
    ("landmark_samples", {}),
    ("max_context_size", {}),
    ("max_wait", {}),
    ("soon_window", {"max_wait": MAX_PARAM, "history_steps": MAX_PARAM}),
    ("iac_window", {}),
    ("dbn_plan_deadline", {}),
]


@pytest.mark.parametrize(("field", "partners"), MEMORY_FIELDS)
def test_a_parameter_that_sizes_memory_at_its_largest_is_refused_naming_it(
    budget_client, field, partners
):
    client = budget_client(2 * GIB)
    params = {field: MAX_PARAM, **partners}
    response = client.post("/api/runs", json={"steps": 100_000_000, "params": params})
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    blamed = "history_steps" if field == "soon_window" else field  # the costliest given
    assert detail.startswith(f"params.{blamed}: {blamed} = {MAX_PARAM} makes this run need about ")
    assert "over the 2 GiB a run may use (QLAP_RUN_MEMORY)" in detail
    assert client.get("/api/runs").json() == []  # nothing was created


def test_the_refusal_says_what_fits_and_that_fits(budget_client, monkeypatch, app_settings):
    import app.runs.manager as manager

    client = budget_client(2 * GIB)
    detail = client.post("/api/runs", json={"params": {"history_steps": MAX_PARAM}}).json()
    fits = int(detail["detail"].rsplit("at most about ", 1)[1].split()[0])
    config = RunConfig(params=dataclasses.replace(Params(), history_steps=fits))
    every = app_settings.log_every
    assert estimate(config, every) <= 2 * GIB
    with pytest.raises(MemoryBudgetExceeded):
        check_budget(
            dataclasses.replace(
                config, params=config.params.with_overrides({"history_steps": fits + 1000})
            ),
            2 * GIB,
            every,
        )
    started = []
    monkeypatch.setattr(manager.RunManager, "_spawn", lambda self, *a, **k: started.append(a))
    accepted = client.post("/api/runs", json={"params": {"history_steps": fits}})
    assert accepted.status_code == 201, accepted.text
    assert len(started) == 1


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(Params)])
def test_every_parameter_at_its_largest_is_refused_or_within_the_budget(field):
    """Every numeric field at its largest allowed value (1e9, its partners raised with it):
    either the budget refuses it, or the estimate says it fits, because the field sizes no
    memory the estimate does not count (the OS limit backs the estimate)."""
    default = getattr(Params(), field)
    if isinstance(default, bool) or not isinstance(default, int | float):
        return
    values = {field: MAX_PARAM if isinstance(default, int) else float(MAX_PARAM)}
    if field in ("soon_window", "event_landmark_lead"):
        values.update(max_wait=MAX_PARAM, history_steps=MAX_PARAM)
    if field == "babble_min_steps":
        values["babble_max_steps"] = MAX_PARAM
    if field.endswith(("probability", "reliability", "rate", "epsilon", "discount")):
        values[field] = 1.0
    try:
        params = Params().with_overrides(values)
    except ValueError:
        return  # out of its range
    config = RunConfig(steps=100_000_000, params=params)
    sized = {term.field for term in terms(config)}
    try:
        check_budget(config, 4 * GIB)
    except MemoryBudgetExceeded as refused:
        assert refused.field in sized
        return
    assert f"params.{field}" not in sized or estimate(config) <= 4 * GIB


def test_contradictory_parameters_are_422_and_a_cli_error(client, capsys, tmp_path):
    from app.cli import main

    response = client.post(
        "/api/runs", json={"params": {"babble_min_steps": 20, "babble_max_steps": 5}}
    )
    assert response.status_code == 422
    assert response.json()["message"] == (
        "params: Value error, babble_min_steps (20) must be at most babble_max_steps (5)"
    )
    assert client.get("/api/runs").json() == []
    code = main(
        [
            "run",
            "--steps",
            "10",
            "--set",
            "babble_min_steps=20",
            "--set",
            "babble_max_steps=5",
            "--quiet",
        ]
    )
    assert code == 2
    assert capsys.readouterr().err == (
        "qlap run: error: babble_min_steps (20) must be at most babble_max_steps (5)\n"
    )
    study = ["experiment", "--agents", "1", "--steps", "10", "--evaluate-every", "10"]
    study += ["--db", str(tmp_path / "s.db")]
    code = main([*study, "--set", "soon_window=500"])
    assert code == 2
    assert capsys.readouterr().err == (
        "qlap experiment: error: soon_window (500) must be at most max_wait (150)\n"
    )
    assert main([*study, "--set", "history_steps=1000000000"]) == 2
    assert capsys.readouterr().err.startswith(
        "qlap experiment: error: params.history_steps: history_steps = 1000000000 makes"
    )
    assert main(["run", "--steps", "10", "--set", "landmark_samples=1000000000"]) == 2
    assert capsys.readouterr().err.startswith(
        "qlap run: error: params.landmark_samples: landmark_samples = 1000000000 makes"
    )


def test_a_run_that_over_allocates_fails_alone(budget_client, monkeypatch, wait_for):
    """The estimate mistaken (here: made to say 0), a run allocating 30 000 000 history rows
    (over 2 GiB) under a 1 GiB limit fails at once with the reason, while the server and
    another run go on."""
    import app.runs.manager as manager

    client = budget_client(GIB)
    monkeypatch.setattr(manager, "check_budget", lambda *args, **kwargs: 0)
    other = _start(client, steps=1500, evaluate_every=None)["id"]
    bomb = _start(client, steps=1500, evaluate_every=None, params={"history_steps": 30_000_000})[
        "id"
    ]
    wait_for(lambda: _status(client, bomb) == "failed", timeout=120)
    error = client.get(f"/api/runs/{bomb}").json()["error"]
    assert error.startswith("MemoryError: Unable to allocate ")
    assert "for an array with shape (30000000, " in error  # the history buffer
    assert error.endswith(
        "(over the run's memory limit of 1 GiB, QLAP_RUN_MEMORY; lower the parameters that "
        "size its buffers)"
    )
    assert client.get("/api/health").status_code == 200
    wait_for(lambda: _status(client, other) == "finished", timeout=240)
    assert client.get(f"/api/runs/{other}").json()["error"] is None


def test_a_stop_during_a_big_allocation_ends_the_run_within_2_s(
    budget_client, monkeypatch, wait_for
):
    """A run whose buffers take a while to fill (1.8 GiB of history), stopped while its
    worker is starting: the stop answers 200 (ended within its 2 s), the run ``stopped``."""
    import app.runs.manager as manager

    client = budget_client(4 * GIB)
    monkeypatch.setattr(manager, "check_budget", lambda *args, **kwargs: 0)
    run_id = _start(
        client, steps=100_000, evaluate_every=None, params={"history_steps": 20_000_000}
    )["id"]
    wait_for(lambda: client.get(f"/api/runs/{run_id}").json()["pid"] is not None, timeout=60)
    stopped = client.post(f"/api/runs/{run_id}/stop")
    assert stopped.status_code == 200, stopped.text
    assert stopped.json()["status"] == "stopped"
    assert stopped.json()["error"] in (  # ended while allocating, or stopped by itself just after
        None,
        "stopped while starting: it did not stop within 1.5 s, so it was ended; it resumes "
        "from its last checkpoint",
    )


def test_the_os_limit_fails_an_allocation_past_the_budget_and_not_one_within():
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "from app.runs.memory import limit_memory\n"
        "limit_memory(256 * 2**20)\n"
        "np.ones(64 * 2**20 // 8)\n"
        "try:\n"
        "    np.ones(512 * 2**20 // 8)\n"
        "except MemoryError as error:\n"
        "    print(type(error).__name__, str(error)[:30])\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "MemoryError Unable to allocate 512. MiB fo\n"
