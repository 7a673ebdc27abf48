"""The REST API on real workers (app/api/, app/runs/manager.py): lifecycle, metrics, every error."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest


def test_start_list_metrics_grow_stop_delete(client, wait_for):
    run = client.start_run(name="first", seed=4, steps=10_000_000, evaluate_every=None)
    assert (run["name"], run["status"], run["steps"]) == ("first", "created", 10_000_000)
    assert run["config"]["seed"] == 4
    assert run["config"]["evaluate_every"] is None
    assert [r["id"] for r in client.get("/api/runs").json()] == [run["id"]]

    wait_for(lambda: client.run_status(run["id"]) == "running")
    early = client.get(f"/api/runs/{run['id']}/pairs", params={"consequent": "bang→1"})
    assert early.status_code == 409
    assert early.json() == {
        "detail": f"run {run['id']} has no checkpoint yet: one is written "
        "every checkpoint_every steps and when the run stops"
    }
    first = wait_for(lambda: client.get(f"/api/runs/{run['id']}/metrics").json())
    last_step = first[-1]["step"]
    later = wait_for(
        lambda: client.get(f"/api/runs/{run['id']}/metrics", params={"since": last_step}).json()
    )
    assert all(row["step"] > last_step for row in later)
    assert later[0]["step"] % 200 == 0

    stopped = client.post(f"/api/runs/{run['id']}/stop")  # answers once the run has stopped
    assert stopped.status_code == 200
    assert stopped.json()["status"] == "stopped", stopped.json()["error"]
    body = stopped.json()
    assert last_step < body["step"] < body["steps"]  # stopped midway, by the request
    assert body["checkpoint"].endswith(f"step-{body['step']}")
    assert body["view_url"] == f"/viser/{body['id']}/"

    again = client.post(f"/api/runs/{run['id']}/stop")
    assert again.status_code == 409
    assert again.json() == {"detail": f"run {run['id']} is stopped, not running"}

    checkpoints = Path(body["checkpoint"]).parent
    assert checkpoints.is_dir()
    assert client.delete(f"/api/runs/{run['id']}").status_code == 204
    assert client.get(f"/api/runs/{run['id']}").status_code == 404
    assert not checkpoints.exists()


def test_finished_run_exports_and_structure(client, wait_for):
    run = client.start_run(steps=2400, evaluate_every=None)
    wait_for(lambda: client.run_status(run["id"]) == "finished")
    metrics = client.get(f"/api/runs/{run['id']}/metrics").json()
    assert [row["step"] for row in metrics] == list(range(200, 2401, 200))
    assert metrics[-1]["dbns"] >= 1

    csv = client.get(f"/api/runs/{run['id']}/export.csv")
    assert csv.headers["content-type"].startswith("text/csv")
    lines = csv.text.strip().splitlines()
    assert lines[0].startswith("run_id,step,wall_time,dbns,plans")
    assert len(lines) == 13

    export = client.get(f"/api/runs/{run['id']}/export.json").json()
    assert set(export) == {
        "run",
        "metrics",
        "evaluations",
        "landmark_changes",
        "action_changes",
        "structure",
    }
    assert export["run"]["status"] == "finished"
    assert len(export["metrics"]) == 12

    landmarks = client.get(f"/api/runs/{run['id']}/landmarks").json()
    assert landmarks["step"] == 2400
    assert landmarks["landmarks"]["u_x"] == [0.0]
    assert {c["variable"] for c in landmarks["changes"]} >= {"u_x", "u_y"}
    actions = client.get(f"/api/runs/{run['id']}/actions").json()
    assert "qa(u_x, 0)" in {a["name"] for a in actions["actions"]}
    dbns = client.get(f"/api/runs/{run['id']}/dbns").json()
    assert len(dbns["dbns"]) == metrics[-1]["dbns"]

    pairs = client.get(
        f"/api/runs/{run['id']}/pairs",
        params={"consequent": "h_x'->+", "top": 2, "min_successes": 5},
    )
    assert pairs.status_code == 200, pairs.text
    body = pairs.json()
    assert body["step"] == 2400 and body["checkpoint"].endswith("step-2400")
    assert body["pairs_found"] == 15 and body["rules"]["min_antecedent_count"] == 25
    first, second = body["pairs"]
    assert (first["antecedent"], first["n_antecedent"], first["n_pair"]) == ("u_x→(0, +∞)", 46, 46)
    assert first["blockers"] == ["the DBN exists"]
    assert first["verdict"] == "the DBN exists: DBN#6⟨∅ : u_x→(0, +∞) ⇒ h_x'→+⟩ brel 0.98, a plan"
    assert (second["antecedent"], second["probability"]) == ("h_y'→0", 0.2571)
    assert second["blockers"] == [
        "P(soon E2 | E1) < min_pair_lift · P(soon E2)",
        "restriction 1: E1 is not a motor event and not reliably predicted",
    ]
    assert second["predictor"]["text"] == "DBN#12⟨h_y' : u_x→(−∞, 0) ⇒ h_y'→0⟩"
    for params, words in (
        ({"consequent": "bang->2"}, "its events on bang: bang→1"),
        ({}, "give a consequent or an antecedent (or both)"),
        ({"consequent": ""}, "give a consequent or an antecedent (or both)"),
    ):
        refused = client.get(f"/api/runs/{run['id']}/pairs", params=params)
        assert refused.status_code == 422 and words in refused.json()["detail"]
    assert client.get(f"/api/runs/{run['id']}/pairs", params={"top": 0}).status_code == 422

    ladder = client.get(f"/api/runs/{run['id']}/ladder")
    assert ladder.status_code == 200, ladder.text
    chain = ladder.json()
    assert chain["step"] == 2400 and chain["checkpoint"].endswith("step-2400")
    assert len(chain["links"]) == 11 and chain["links"][-1]["name"] == "falls ⇒ bang"
    assert chain["task"] == {"action": "qa(bang, 1)", "exists": False}

    events = client.get(f"/api/runs/{run['id']}/events", params={"since": 2000})
    assert events.headers["content-type"].startswith("text/event-stream")
    blocks = [b for b in events.text.split("\n\n") if b.strip()]
    assert blocks[0].startswith("id: 2400\nevent: metrics\ndata: ")
    assert [row["step"] for row in json.loads(blocks[0].split("data: ", 1)[1])] == [2200, 2400]
    assert blocks[-1].startswith("event: run\n")


@pytest.mark.parametrize(
    "path",
    [
        "/api/runs/999",
        "/api/runs/999/metrics",
        "/api/runs/999/evaluations",
        "/api/runs/999/landmarks",
        "/api/runs/999/actions",
        "/api/runs/999/dbns",
        "/api/runs/999/export.csv",
        "/api/runs/999/export.json",
        "/api/runs/999/events",
        "/api/runs/999/pairs?consequent=bang→1",
        "/api/runs/999/ladder",
    ],
)
def test_unknown_run_is_404(client, path):
    response = client.get(path)
    assert response.status_code == 404
    assert response.json() == {"detail": "run 999 not found"}


def test_stop_and_delete_of_unknown_run_are_404(client):
    assert client.post("/api/runs/999/stop").status_code == 404
    assert client.delete("/api/runs/999").status_code == 404


@pytest.mark.parametrize(
    ("config", "field", "words"),
    [
        ({"steps": -5}, "steps", "greater than 0"),
        ({"steps": "many"}, "steps", "valid integer"),
        ({"seed": -1}, "seed", "greater than or equal to 0"),
        ({"hidden": ["bang", "nose"]}, "hidden", "unknown variable(s) nose"),
        ({"hidden": "bang"}, "hidden", "valid list"),
        ({"action_choice": "greedy"}, "action_choice", "'random' or 'iac'"),
        ({"evaluate_every": 0}, "evaluate_every", "greater than 0"),
        ({"episode_end": "never"}, "episode_end", "'task' or 'moved'"),
        ({"colour": "red"}, "colour", "Extra inputs are not permitted"),
        (
            {"params": {"action_choice": "greedy"}},
            "params",
            "action_choice must be one of 'random', 'iac', not 'greedy'",
        ),
        ({"params": {"no_such": 1}}, "params", "unknown parameter 'no_such'"),
        ({"params": {"soon_window": "ten"}}, "params", "bad value for soon_window: 'ten'"),
    ],
)
def test_bad_config_is_422_naming_the_field(client, config, field, words):
    response = client.post("/api/runs", json=config)
    assert response.status_code == 422
    body = response.json()
    assert body["message"].startswith(f"{field}: ")
    assert words in body["message"]
    assert body["detail"][0]["loc"][-1] == field
    assert client.get("/api/runs").json() == []


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("[1, 2]", "body: Input should be a valid dictionary"),
        ("{not json", "body: JSON decode error"),
    ],
)
def test_a_body_that_is_no_config_is_422(client, body, message):
    response = client.post("/api/runs", content=body, headers={"Content-Type": "application/json"})
    assert response.status_code == 422
    assert response.json()["message"].startswith(message)


def test_bad_query_is_422(client):
    response = client.get("/api/runs/1/metrics", params={"since": "soon"})
    assert response.status_code == 422
    assert response.json()["message"].startswith("query.since: ")


def test_beyond_the_run_limit_is_429_and_running_run_cannot_be_deleted(client, wait_for):
    first = client.start_run(steps=10_000_000, evaluate_every=None)
    second = client.start_run(steps=10_000_000, evaluate_every=None)
    third = client.post("/api/runs", json={"steps": 100})
    assert third.status_code == 429
    assert third.json() == {"detail": "2 run(s) already going, the most allowed (QLAP_MAX_RUNS)"}
    deleted = client.delete(f"/api/runs/{first['id']}")
    assert deleted.status_code == 409
    assert "stop it before deleting it" in deleted.json()["detail"]
    wait_for(lambda: client.run_status(second["id"]) == "running")
    halted = client.post(f"/api/runs/{second['id']}/stop").json()
    assert halted["status"] == "stopped", halted["error"]
    assert client.start_run(steps=100, evaluate_every=None)["status"] == "created"


def test_variables_lists_the_hideable_sensors(client):
    assert client.get("/api/variables").json() == {
        "hideable": ["h_x", "h_y", "x_rl", "x_lr", "y_tb", "z_f", "bang", "e_l", "e_r", "e_t"]
    }


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_stop_during_an_evaluation_is_prompt_and_leaves_a_checkpoint(client, wait_for):
    run = client.start_run(steps=10_000_000, evaluate_every=200, evaluation_episodes=150)
    wait_for(lambda: client.run_status(run["id"]) == "running")
    pid = client.get(f"/api/runs/{run['id']}").json()["pid"]
    # 200 steps take well under 0.5 s of CPU, the evaluation's 150 episodes many seconds:
    # half a second of CPU after "running" is well inside the first evaluation (step 200)
    busy_from = cpu_seconds(pid)
    wait_for(lambda: cpu_seconds(pid) - busy_from >= 0.5)
    response = client.post(f"/api/runs/{run['id']}/stop")
    assert response.status_code == 200  # stopped within the 2 s a stop request waits
    body = response.json()
    assert (body["status"], body["step"]) == ("stopped", 200), body["error"]
    assert body["checkpoint"].endswith("step-200")
    assert client.get(f"/api/runs/{run['id']}/evaluations").json() == []  # left half way


def test_an_evaluation_of_a_babbling_agent_is_babbling(client, wait_for):
    run = client.start_run(steps=200, evaluate_every=200, evaluation_episodes=150)
    wait_for(lambda: client.run_status(run["id"]) == "finished", timeout=120)
    evaluations = client.get(f"/api/runs/{run['id']}/evaluations").json()
    assert [e["step"] for e in evaluations] == [200]
    assert evaluations[0]["episodes"] == 150
    # no qa(bang, 1) at step 200: no episode called it, and the agent's episodes are babbling's
    assert (evaluations[0]["called_episodes"], evaluations[0]["paired_difference"]) == (0, 0.0)


def test_a_run_going_in_another_process_cannot_be_stopped_or_deleted_here(client, app_settings):
    from app.db import RunLog

    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10}, study_id=3, condition="transfer")
    log.update_run(run_id, status="running", pid=os.getpid())
    log.close()
    stopped = client.post(f"/api/runs/{run_id}/stop")
    assert stopped.status_code == 409
    assert stopped.json() == {
        "detail": f"run {run_id} is running in study 3, not in this server; stop it there"
    }
    assert client.delete(f"/api/runs/{run_id}").status_code == 409
    assert client.run_status(run_id) == "running"


def test_metrics_fields_select_columns_and_unknown_ones_are_422(client, app_settings):
    from app.db import RunLog
    from tests.app.test_run_log import SNAPSHOT

    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10})
    for step in (100, 200):
        log.log_metrics(
            run_id,
            {
                **SNAPSHOT,
                "step": step,
                "dbns": step // 100,
                "landmarks": {"h_x": [0.5]},
                "plan_stack": ["qa(bang, 1)"],
                "calls": {},
                "steps_per_second": None,
            },
        )
    log.close()
    rows = client.get(f"/api/runs/{run_id}/metrics", params={"fields": "step,dbns,landmarks"})
    assert rows.json() == [
        {"step": 100, "dbns": 1, "landmarks": {"h_x": [0.5]}},
        {"step": 200, "dbns": 2, "landmarks": {"h_x": [0.5]}},
    ]
    full = client.get(f"/api/runs/{run_id}/metrics", params={"since": 100}).json()
    assert [row["step"] for row in full] == [200]
    assert full[0]["plan_stack"] == ["qa(bang, 1)"]
    assert full[0]["calls"] == {}
    assert full[0]["steps_per_second"] is None
    bad = client.get(f"/api/runs/{run_id}/metrics", params={"fields": "step,colour"})
    assert bad.status_code == 422
    assert bad.json()["detail"].startswith("fields: unknown column(s) colour of metrics")


def test_params_reach_the_run_config():
    from app.api.models import RunCreate
    from app.api.runs import run_config

    config = run_config(RunCreate(params={"rest_ends_wait": False, "action_choice": "iac"}))
    assert (config.params.rest_ends_wait, config.params.action_choice) == (False, "iac")
    assert run_config(RunCreate()).params == run_config(RunCreate(params={})).params
