"""The 3D timeline's API (app/api/scene.py), the action hierarchy, pace, and the files the app
serves through its one port (gzip, favicon)."""

from __future__ import annotations

from types import SimpleNamespace

from app.db import RunLog
from app.runs.record import SceneRecorder


class StillWorld:
    """A world whose hand walks along x, one unit a step; the block stays put."""

    scene_version = 1
    block_length = 2.0
    block_on_floor = False

    def __init__(self):
        self.step = 0

    def hand_position(self):
        return float(self.step), 1.0

    def block_pose(self):
        return (0.5, 2.5, 7.5), (0.0, 0.0, 0.0, 1.0)


def logged_run(app_settings, steps=2500, structure=None, status="finished"):
    """A run row with ``steps + 1`` recorded steps (and a structure), written as a worker does."""
    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": steps, "seed": 3})
    recorder = SceneRecorder(run_id)
    world = StillWorld()
    agent = SimpleNamespace(exploration_action="babble", plan_stack=[])
    for step in range(steps + 1):
        world.step = step
        if step == 2000:
            agent.exploration_action, agent.plan_stack = "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 4]"]
        recorder.capture(step, world, agent)
    log.log_scene(recorder.take_rows())
    if structure is not None:
        log.log_structure(run_id, steps, structure)
    log.set_status(run_id, status)
    log.close()
    return run_id


def test_a_finished_run_s_scene_opens_at_its_last_steps(client, app_settings):
    run_id = logged_run(app_settings)
    tail = client.get(f"/api/runs/{run_id}/scene", params={"count": 3}).json()
    assert (tail["first"], tail["last"], tail["start"]) == (0, 2500, 2498)
    assert tail["steps"] == [2498, 2499, 2500]
    assert tail["hand_x"] == [2498.0, 2499.0, 2500.0]
    assert tail["length"] == [2.0, 2.0, 2.0]
    assert tail["focus"] == [[2498, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 4]"]]]


def test_any_step_can_be_read_with_the_focus_in_force(client, app_settings):
    run_id = logged_run(app_settings)
    answer = client.get(f"/api/runs/{run_id}/scene", params={"start": 1998, "count": 4}).json()
    assert answer["steps"] == [1998, 1999, 2000, 2001]
    assert answer["flags"] == [0, 0, 0, 0]
    assert answer["focus"] == [
        [1998, "babble", []],
        [2000, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 4]"]],
    ]
    first = client.get(f"/api/runs/{run_id}/scene", params={"start": 0, "count": 1}).json()
    assert first["flags"] == [2]  # the first block is new


def test_scene_errors_are_4xx_with_a_message(client, app_settings):
    assert client.get("/api/runs/99/scene").status_code == 404
    assert client.get("/api/runs/99/scene").json() == {"detail": "run 99 not found"}
    run_id = logged_run(app_settings, steps=10)
    too_many = client.get(f"/api/runs/{run_id}/scene", params={"count": 5001})
    assert too_many.status_code == 422
    assert too_many.json()["message"] == "query.count: Input should be less than or equal to 5000"
    empty_run = RunLog(app_settings.db_path)
    empty = empty_run.create_run({"steps": 5})
    empty_run.close()
    nothing = client.get(f"/api/runs/{empty}/scene").json()
    assert (nothing["first"], nothing["last"], nothing["steps"]) == (None, None, [])


def test_geometry_has_the_table_on_legs_and_the_robot(client):
    geometry = client.get("/api/scene/geometry").json()
    names = [box["name"] for box in geometry["fixed"]]
    assert names == ["floor", "table", "leg 0", "leg 1", "leg 2", "leg 3", "torso", "head"]
    table = geometry["fixed"][1]
    assert table["size"] == [10.0, 5.0, 0.5]
    assert (geometry["hand_size"], geometry["hand_height"]) == (0.8, 7.5)
    assert geometry["shoulder"][1] < -1.5  # behind the hand's nearest reach


def test_pace_of_a_run_that_is_not_going_is_a_409(client, app_settings):
    run_id = logged_run(app_settings, steps=10)
    answer = client.post(f"/api/runs/{run_id}/pace", json={"pace": 20})
    assert answer.status_code == 409
    assert answer.json() == {"detail": f"run {run_id} is finished, not running"}
    bad = client.post(f"/api/runs/{run_id}/pace", json={"pace": -1})
    assert bad.status_code == 422
    assert bad.json()["message"] == "pace: Input should be greater than or equal to 0"
    assert client.post("/api/runs/99/pace", json={"pace": 20}).status_code == 404


def test_a_going_run_s_pace_is_stored_for_its_worker(client, app_settings):
    run_id = logged_run(app_settings, steps=10, status="running")
    answer = client.post(f"/api/runs/{run_id}/pace", json={"pace": 20})
    assert answer.status_code == 200, answer.text
    assert answer.json()["pace"] == 20.0
    unlimited = client.post(f"/api/runs/{run_id}/pace", json={"pace": None})
    assert unlimited.json()["pace"] is None


STRUCTURE = {
    "actions": [
        {"name": "qa(u_x, (0, +∞))", "motor": True, "status": "closed", "plans": []},
        {
            "name": "qa(x_rl, 0)",
            "event": "x_rl→0",
            "variable": "x_rl",
            "motor": False,
            "status": "open",
            "rate": 0.5,
            "attempts": 4,
            "successes": 2,
            "plans": [7],
            "created_at": 4000,
            "calls": {"exploration": 3, "subaction": 1},
        },
    ],
    "plans": [
        {
            "id": 7,
            "action": "qa(x_rl, 0)",
            "antecedent": "qa(u_x, (0, +∞))",
            "context": ["h_y"],
            "rate": 0.5,
            "attempts": 4,
            "successes": 2,
            "states": 3,
            "created_at": 6000,
        }
    ],
    "dbns": [
        {
            "id": 7,
            "antecedent": "u_x→(0, +∞)",
            "consequent": "x_rl→0",
            "context": ["h_y"],
            "brel": 0.8,
            "entropy": 0.3,
            "deterministic": True,
            "plan": True,
            "created_at": 2000,
        }
    ],
}


def test_the_hierarchy_nests_plans_dbns_and_subactions(client, app_settings):
    run_id = logged_run(app_settings, steps=10, structure=STRUCTURE)
    tree = client.get(f"/api/runs/{run_id}/hierarchy").json()
    assert tree["step"] == 10
    assert tree["motor_actions"] == ["qa(u_x, (0, +∞))"]
    (action,) = tree["actions"]
    assert (action["name"], action["status"], action["calls"]) == (
        "qa(x_rl, 0)",
        "open",
        {"exploration": 3, "subaction": 1},
    )
    assert action["plans"] == [
        {
            "id": 7,
            "subaction": "qa(u_x, (0, +∞))",
            "antecedent_action": "qa(u_x, (0, +∞))",
            "context": ["h_y"],
            "rate": 0.5,
            "attempts": 4,
            "successes": 2,
            "created_at": 6000,
            "dbn": {
                "id": 7,
                "antecedent": "u_x→(0, +∞)",
                "consequent": "x_rl→0",
                "context": ["h_y"],
                "brel": 0.8,
                "created_at": 2000,
            },
        }
    ]
    assert tree["glossary"]["x_rl"] == (
        "the hand's right side minus the block's left side (0: touching it from the left)"
    )
    nothing = client.get(f"/api/runs/{logged_run(app_settings, steps=5)}/hierarchy").json()
    assert (nothing["step"], nothing["actions"]) == (None, [])


def test_static_files_are_gzipped_and_there_is_a_favicon(client):
    plotly = client.get("/static/plotly.min.js", headers={"Accept-Encoding": "gzip"})
    assert plotly.status_code == 200
    assert plotly.headers["content-encoding"] == "gzip"
    assert plotly.num_bytes_downloaded < 2_000_000 < len(plotly.content)  # 4.8 MB unpacked
    icon = client.get("/favicon.ico")
    assert (icon.status_code, icon.headers["content-type"]) == (200, "image/svg+xml")
    page = client.get("/", headers={"Accept-Encoding": "gzip"})
    assert page.headers["content-encoding"] == "gzip"
    assert '<script defer src="/static/view.js"></script>' in page.text
    assert "<script src=" not in page.text  # every script deferred: the page paints at once


def test_a_study_agent_s_pace_is_a_409(client, app_settings):
    log = RunLog(app_settings.db_path)
    run_id = log.create_run({"steps": 10}, study_id=7, condition="transfer")
    log.set_status(run_id, "running")
    log.close()
    answer = client.post(f"/api/runs/{run_id}/pace", json={"pace": 20})
    assert answer.status_code == 409
    assert answer.json() == {
        "detail": f"run {run_id} is an agent of study 7; it goes with its study"
    }
