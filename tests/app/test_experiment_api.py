"""The studies REST API (app/api/studies.py): start a tiny study, watch it land in the log,
read its curves and CSV, and every error answered with a status, never a 500."""

import csv
import io

import pytest

TINY = {
    "name": "api-tiny",
    "agents": 1,
    "steps": 1000,
    "evaluate_every": 500,
    "episodes": 2,
    "checkpoint_every": 500,
    "seed": 3,
    "workers": 2,
}


@pytest.fixture
def finished_study(client, wait_for):
    response = client.post("/api/studies", json=TINY)
    assert response.status_code == 201, response.text
    study_id = response.json()["id"]
    wait_for(
        lambda: client.get(f"/api/studies/{study_id}").json()["status"] in ("finished", "failed"),
        timeout=120,
    )
    return study_id


def test_a_study_started_over_rest_finishes_with_its_runs_in_the_log(client, finished_study):
    study = client.get(f"/api/studies/{finished_study}").json()
    assert study["status"] == "finished" and study["alive"] is False
    assert study["progress"] == {
        "transfer": {"runs": 1, "finished": 1, "steps": 2000},
        "non-transfer": {"runs": 1, "finished": 1, "steps": 1000},
    }
    runs = client.get("/api/runs", params={"study_id": finished_study}).json()
    assert sorted((r["condition"], r["status"]) for r in runs) == [
        ("non-transfer", "finished"),
        ("transfer", "finished"),
    ]
    assert [s["id"] for s in client.get("/api/studies").json()] == [finished_study]


def test_the_summary_and_csv_carry_the_logged_evaluations(client, finished_study):
    runs = {
        r["condition"]: r
        for r in client.get("/api/runs", params={"study_id": finished_study}).json()
    }
    summary = client.get(f"/api/studies/{finished_study}/summary").json()
    assert [f["key"] for f in summary["figures"]] == [
        "fig3_reward",
        "fig4_bang_calls",
        "fig5_hand_block_calls",
        "fig6_dbns",
    ]
    reward = {t["condition"]: t for t in summary["figures"][0]["traces"] if t["series"] == "reward"}
    rows = list(
        csv.DictReader(io.StringIO(client.get(f"/api/studies/{finished_study}/agents.csv").text))
    )
    assert len(rows) == 4
    for condition, offset in (("non-transfer", 0), ("transfer", 1000)):
        metrics = client.get(f"/api/runs/{runs[condition]['id']}/metrics").json()
        assert reward[condition]["steps"] == [500, 1000]
        assert reward[condition]["agents"] == [1, 1]
        logged = [r for r in rows if r["condition"] == condition]
        assert [int(r["absolute_step"]) for r in logged] == [offset + 500, offset + 1000]
        assert [float(r["reward"]) for r in logged] == reward[condition]["mean"]
        assert metrics, "the run logged no metrics"


def test_errors_are_named(client):
    assert client.get("/api/studies/99").status_code == 404
    assert client.get("/api/studies/nope/summary").status_code == 404
    bad = client.post("/api/studies", json={**TINY, "steps": 750})
    assert bad.status_code == 422 and "multiple of evaluate_every" in bad.json()["detail"]
    assert client.post("/api/studies", json={**TINY, "agents": 0}).status_code == 422
    assert client.post("/api/studies", json={**TINY, "conditions": ["other"]}).status_code == 422
    assert client.post("/api/studies", json={**TINY, "episode_end": "never"}).status_code == 422


def test_stopping_a_finished_study_is_a_conflict(client, finished_study):
    assert client.post(f"/api/studies/{finished_study}/stop").status_code == 409
    assert client.post(f"/api/studies/{finished_study}/resume").status_code == 409


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"ray_address": "10.0.0.5:6379"}, "ray_address needs backend ray"),
        ({"backend": "ray", "ray_address": "head; rm -rf /"}, "ray_address"),
        ({"checkpoints": "relative/folder"}, "checkpoints"),
        ({"checkpoints": "http://example.com/x"}, "checkpoints"),
        ({"backend": "slurm"}, "backend"),
        ({"backend": "ray"}, "backend ray needs the ray_address"),
    ],
)
def test_how_a_study_runs_is_validated(client, fields, message):
    response = client.post("/api/studies", json={**TINY, **fields})
    assert response.status_code == 422
    assert message in response.text


@pytest.mark.parametrize(
    "folder", ["/no/such/folder/anywhere", "/etc", "/etc/ssl", "/tmp", "{data}/../elsewhere"]
)
def test_a_local_store_outside_the_data_folder_is_refused_saying_nothing_of_it(
    client, app_settings, folder
):
    """Whether the folder exists or not, the answer is the same: it tells nothing of the
    server's files."""
    checkpoints = folder.format(data=app_settings.data_dir)
    response = client.post("/api/studies", json={**TINY, "checkpoints": checkpoints})
    assert (response.status_code, response.json()) == (
        422,
        {
            "detail": "checkpoints: a folder for the agents' checkpoints must lie under the "
            "server's data folder (QLAP_DATA), or be an s3://, gs:// or az:// URL"
        },
    )
    assert client.get("/api/studies").json() == []


def test_a_study_keeps_the_checkpoint_store_it_was_started_with(client, wait_for, tmp_path):
    store = tmp_path / "shared-store"
    store.mkdir()
    response = client.post(
        "/api/studies", json={**TINY, "name": "stored", "checkpoints": str(store)}
    )
    assert response.status_code == 201, response.text
    study_id = response.json()["id"]
    wait_for(
        lambda: client.get(f"/api/studies/{study_id}").json()["status"] in ("finished", "failed"),
        timeout=120,
    )
    shown = client.get(f"/api/studies/{study_id}").json()
    assert (shown["status"], shown["checkpoints"]) == ("finished", str(store))
    runs = client.get("/api/runs", params={"study_id": study_id}).json()
    assert sorted(p.name for p in store.iterdir()) == sorted(f"run-{r['id']}" for r in runs)
    # the run's diagnostics find its checkpoints in the study's own store
    ladder = client.get(f"/api/runs/{runs[0]['id']}/ladder")
    assert ladder.status_code == 200, ladder.text
    assert ladder.json()["checkpoint"].startswith(str(store))
