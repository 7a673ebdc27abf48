"""Bad input is a 4xx, never a 500: bounded integers, no
booleans for integers, reveal_at within steps, params finite and in range, fields deduplicated,
study keys, no server paths or tracebacks in answers, the schema's declared content types."""

from __future__ import annotations

import json

import pytest

from tests.app.test_run_log import SNAPSHOT

BIG = str(2**63)


def logged_run(app_settings, rows=2, status=None):
    from app.db import RunLog

    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10})
    for step in range(1, rows + 1):
        log.log_metrics(run_id, {**SNAPSHOT, "step": step * 100, "dbns": step})
    if status:
        log.set_status(run_id, status)
    log.close()
    return run_id


@pytest.mark.parametrize(
    "path",
    [
        f"/api/runs/{BIG}",
        f"/api/runs/{BIG}/metrics",
        f"/api/runs/{BIG}/events",
        f"/api/runs/{BIG}/dbns",
        f"/api/runs/{BIG}/export.csv",
        "/api/runs/0",
        f"/api/runs/1/metrics?since={BIG}",
        f"/api/runs/1/metrics?limit={BIG}",
        f"/api/runs/1/evaluations?since={BIG}",
        f"/api/runs/1/events?since={BIG}",
        f"/api/runs?study_id={BIG}",
        f"/api/runs/1/pairs?consequent=x&min_successes={BIG}",
        "/api/runs/-1",
        "/api/runs/1/metrics?since=-2",
    ],
)
def test_integers_out_of_range_are_422(client, path):
    response = client.get(path)
    assert response.status_code == 422, response.text
    assert response.json()["detail"][0]["type"] in ("less_than_equal", "greater_than_equal")


def test_out_of_range_ids_in_writes_are_422(client):
    assert client.post(f"/api/runs/{BIG}/stop").status_code == 422
    assert client.post(f"/api/runs/{BIG}/resume").status_code == 422
    assert client.delete(f"/api/runs/{BIG}").status_code == 422


@pytest.mark.parametrize(
    ("config", "words"),
    [
        ({"steps": True}, "steps: Input should be a valid integer"),
        ({"seed": False}, "seed: Input should be a valid integer"),
        ({"steps": "100"}, "steps: Input should be a valid integer"),
        ({"steps": 100.5}, "steps: Input should be a valid integer"),
        ({"steps": b"1".decode()}, "steps: Input should be a valid integer"),
        ({"evaluation_episodes": True}, "evaluation_episodes: Input should be a valid integer"),
        (
            {"steps": 100, "reveal_at": 101, "hidden": ["bang"]},
            "body: Value error, reveal_at (101) must not be beyond steps (100)",
        ),
        ({"evaluate_every": 2**63}, "evaluate_every: Input should be less than or equal to"),
        (
            {"params": {"soon_window": -10}},
            "params: Value error, soon_window = -10 is out of range: an integer in [1, 1000000000]",
        ),
        (
            {"params": {"epsilon": 1.5}},
            "params: Value error, epsilon = 1.5 is out of range: a number in [0.0, 1.0]",
        ),
        (
            {"params": {"min_pair_lift": -1.0}},
            "params: Value error, min_pair_lift = -1.0 is out of range: a number in [0.0, 10",
        ),
        ({"params": {"rest_ends_wait": 1}}, "params: Value error, bad value for rest_ends_wait"),
    ],
)
def test_wrong_configs_are_422_naming_the_field(client, config, words):
    response = client.post("/api/runs", json=config)
    assert response.status_code == 422
    assert response.json()["message"].startswith(words)
    assert client.get("/api/runs").json() == []


@pytest.mark.parametrize("number", ["1e999", "-1e999", "NaN", "Infinity"])
def test_params_must_be_finite(client, number):
    body = f'{{"params": {{"min_pair_lift": {number}}}}}'
    response = client.post("/api/runs", content=body, headers={"Content-Type": "application/json"})
    assert response.status_code == 422
    assert "min_pair_lift = " in response.json()["message"]
    assert "is out of range: a number in [0.0, 1000000000]" in response.json()["message"]


def test_a_negative_param_whose_default_is_negative_is_fine():
    from app.api.models import RunCreate

    assert RunCreate(params={"step_reward": -0.5}).params == {"step_reward": -0.5}


def test_fields_are_deduplicated_and_bounded(client, app_settings):
    run_id = logged_run(app_settings)
    many = ",".join(["step", "dbns"] * 100)
    rows = client.get(f"/api/runs/{run_id}/metrics", params={"fields": many})
    assert rows.status_code == 200
    assert rows.json() == [{"step": 100, "dbns": 1}, {"step": 200, "dbns": 2}]
    long = client.get(f"/api/runs/{run_id}/metrics", params={"fields": "step," * 1000})
    assert long.status_code == 422


@pytest.mark.parametrize("key", ["%C2%B3", "%D9%A3", BIG, "99", "no-such"])
def test_unknown_study_keys_are_404_without_a_path(client, key):
    response = client.get(f"/api/studies/{key}")
    assert response.status_code == 404
    assert response.json()["detail"].startswith("study ")
    assert "/" not in response.json()["detail"] and ".db" not in response.json()["detail"]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"agents": 10**6}, "agents"),
        ({"workers": 10**6}, "workers"),
        ({"agents": True}, "agents"),
        ({"steps": 2**63}, "steps"),
        ({"seed": 2**40}, "seed"),
        ({"episodes": 10**9}, "episodes"),
        ({"name": ""}, "name"),
        ({"colour": 1}, "colour"),
    ],
)
def test_study_sizes_are_bounded(client, change, field):
    response = client.post("/api/studies", json={"agents": 1, "workers": 1, **change})
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"][-1] == field
    assert client.get("/api/studies").json() == []


def test_a_strange_last_event_id_falls_back_to_since(client, app_settings):
    run_id = logged_run(app_settings, status="finished")
    for resume in ("³".encode(), b"9" * 40, b"-", b"1e3"):
        response = client.get(
            f"/api/runs/{run_id}/events", params={"since": 100}, headers={"Last-Event-ID": resume}
        )
        assert response.status_code == 200
        first = response.text.split("\n\n")[0]
        assert first.startswith("id: 200\nevent: metrics\n")


def test_a_bug_is_a_500_that_names_no_file(app_settings, monkeypatch):
    from fastapi.testclient import TestClient

    from app import db
    from app.main import create_app

    def broken(*args, **kwargs):
        raise RuntimeError("secret /srv/data/qlap.db line 12")

    monkeypatch.setattr(db, "list_runs", broken)
    with TestClient(create_app(app_settings), raise_server_exceptions=False) as client:
        response = client.get("/api/runs")
    assert response.status_code == 500
    assert response.json() == {"detail": "internal server error (logged by the server)"}


def test_the_schema_declares_csv_event_streams_and_error_bodies(client):
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]
    assert (
        "text/event-stream"
        in paths["/api/runs/{run_id}/events"]["get"]["responses"]["200"]["content"]
    )
    assert (
        "text/csv" in paths["/api/runs/{run_id}/export.csv"]["get"]["responses"]["200"]["content"]
    )
    assert (
        "text/csv" in paths["/api/studies/{key}/agents.csv"]["get"]["responses"]["200"]["content"]
    )
    create = paths["/api/runs"]["post"]["responses"]
    assert create["422"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/ErrorBody"
    }
    assert {"409", "429", "503"} <= set(paths["/api/runs/{run_id}/resume"]["post"]["responses"])
    json.dumps(schema)
