"""The recorded scene (app/runs/record.py): every step's poses and focus, chunked, read back."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from app import db as runlog
from app.db import RunLog
from app.runs.record import (
    BANG,
    NEW_BLOCK,
    SceneRecorder,
    decode_focus,
    decode_poses,
    read_scene,
    scene_range,
)


class FakeWorld:
    """Hand at (step, −step), block at x = step / 10 (on the floor at step 5), a new block at
    step 3."""

    def __init__(self):
        self.step = 0
        self.scene_version = 1
        self.block_length = 1.5

    def hand_position(self):
        return float(self.step), -float(self.step)

    def block_pose(self):
        return (self.step / 10, 2.0, 7.5), (0.0, 0.0, 0.0, 1.0)

    @property
    def block_on_floor(self):
        return self.step == 5


def drive(recorder, steps, start=0, stack_from=4):
    world = FakeWorld()
    agent = SimpleNamespace(exploration_action="babble", plan_stack=[])
    for step in range(start, start + steps):
        world.step = step
        if step == 3:
            world.scene_version += 1
            world.block_length = 2.5
        if step >= stack_from:
            agent.exploration_action = "qa(x_rl, 0)"
            agent.plan_stack = ["qa(x_rl, 0) [plan 7]"]
        recorder.capture(step, world, agent)
        recorder.capture(step, world, agent)  # a second look at the same step is ignored
    return recorder


def test_a_chunk_holds_every_step_and_only_the_changes_of_focus():
    recorder = drive(SceneRecorder(run_id=1, chunk_steps=100), 8)
    (row,) = recorder.take_rows()
    assert (row["run_id"], row["start"], row["count"]) == (1, 0, 8)
    poses = decode_poses(row["poses"])
    assert poses.shape == (8, 11) and poses.dtype == np.float32
    assert poses[:, 0].tolist() == [0, 1, 2, 3, 4, 5, 6, 7]
    assert poses[:, 9].tolist() == [1.5, 1.5, 1.5, 2.5, 2.5, 2.5, 2.5, 2.5]
    assert poses[:, 10].tolist() == [NEW_BLOCK, 0, 0, NEW_BLOCK, 0, BANG, 0, 0]
    assert decode_focus(row["focus"]) == [
        [0, "babble", []],
        [4, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7]"]],
    ]


def test_chunks_split_at_their_size_and_each_starts_with_its_focus():
    recorder = drive(SceneRecorder(run_id=1, chunk_steps=3), 8)
    rows = recorder.take_rows()
    assert [(r["start"], r["count"]) for r in rows] == [(0, 3), (3, 3), (6, 2)]
    assert decode_focus(rows[2]["focus"]) == [[6, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7]"]]]
    assert recorder.take_rows() == []  # each step is written once
    world, agent = FakeWorld(), SimpleNamespace(exploration_action="babble", plan_stack=[])
    world.step = 8
    recorder.capture(8, world, agent)
    assert [(r["start"], r["count"]) for r in recorder.take_rows()] == [(8, 1)]


def _logged(tmp_path, recorders):
    path = tmp_path / "qlap.db"
    log = RunLog(path)
    run_id = log.create_run({"steps": 10})
    for recorder in recorders:
        recorder.run_id = run_id
        log.log_scene(recorder.take_rows())
        log.flush()
    log.close()
    return runlog.connect(path, readonly=True), run_id


def test_read_scene_gives_columns_and_the_focus_in_force(tmp_path):
    database, run_id = _logged(tmp_path, [drive(SceneRecorder(1, chunk_steps=3), 8)])
    assert scene_range(database, run_id) == (0, 7)
    scene = read_scene(database, run_id, start=2, count=4)
    assert scene["steps"] == [2, 3, 4, 5]
    assert scene["hand_x"] == [2.0, 3.0, 4.0, 5.0]
    assert scene["hand_y"] == [-2.0, -3.0, -4.0, -5.0]
    assert scene["x"] == [0.2, 0.3, 0.4, 0.5]
    assert scene["length"] == [1.5, 2.5, 2.5, 2.5]
    assert scene["flags"] == [0, NEW_BLOCK, 0, BANG]
    assert scene["focus"] == [[2, "babble", []], [4, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7]"]]]
    assert read_scene(database, run_id, start=50, count=5)["steps"] == []
    database.close()


def test_a_resumed_run_s_newer_chunk_wins(tmp_path):
    first = drive(SceneRecorder(1, chunk_steps=100), 8)
    resumed = drive(SceneRecorder(1, chunk_steps=100), 3, start=5, stack_from=99)
    database, run_id = _logged(tmp_path, [first, resumed])
    scene = read_scene(database, run_id, start=3, count=5)
    assert scene["steps"] == [3, 4, 5, 6, 7]
    assert scene["focus"] == [
        [3, "babble", []],
        [4, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7]"]],
        [5, "babble", []],
    ]
    database.close()


def test_deleting_a_run_deletes_its_record(tmp_path):
    database, run_id = _logged(tmp_path, [drive(SceneRecorder(1), 5)])
    database.close()
    writable = runlog.connect(tmp_path / "qlap.db")
    runlog.delete_run(writable, run_id)
    assert writable.execute("select count(*) from scene_chunks").fetchone() == (0,)
    writable.close()


def test_a_finished_run_is_recorded_from_its_first_to_its_last_step(tmp_path):
    from app.runs.loop import RunConfig
    from app.runs.worker import WorkerSpec, run_worker

    path = tmp_path / "qlap.db"
    config = RunConfig(steps=1200, evaluate_every=None, checkpoint_every=None)
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.close()
    assert run_worker(WorkerSpec(run_id, str(path), config, log_every=500)) == ("finished")
    database = runlog.connect(path, readonly=True)
    assert scene_range(database, run_id) == (0, 1200)
    scene = read_scene(database, run_id, start=1195, count=10)
    assert scene["steps"] == [1195, 1196, 1197, 1198, 1199, 1200]
    assert scene["focus"] == [[1195, "babble", []]]  # motor babbling for the first 20 000 steps
    assert scene["flags"][0] in (0, BANG, NEW_BLOCK)
    assert read_scene(database, run_id, start=0, count=1)["flags"] == [NEW_BLOCK]
    database.close()


class Frame:
    def __init__(self, goal, plan_id):
        self.goal, self.plan_id, self.waiting = goal, plan_id, False


class StackAgent:
    """An agent that shows how its focus is made (``babble``, ``stack``): the recorder takes
    the exploration action and plan stack only when those change."""

    def __init__(self):
        self.babble = None
        self.stack = []
        self.looks = 0

    @property
    def exploration_action(self):
        self.looks += 1
        return (
            "babble" if self.babble is not None else (self.stack[0].goal if self.stack else "none")
        )

    @property
    def plan_stack(self):
        return [
            f"{f.goal} [plan {f.plan_id}{', waiting' if f.waiting else ''}]" for f in self.stack
        ]


def test_the_focus_is_taken_only_when_what_makes_it_changes():
    recorder = SceneRecorder(run_id=1)
    world, agent = FakeWorld(), StackAgent()
    frame = Frame("qa(x_rl, 0)", 7)
    for step in range(10):
        world.step = step
        if step == 2:
            agent.stack = [frame]
        if step == 5:
            frame.waiting = True
        if step == 7:
            agent.stack = [Frame("qa(y_tb, 0)", 9)]
        recorder.capture(step, world, agent)
    assert agent.looks == 4  # steps 0, 2, 5 and 7
    assert decode_focus(recorder.row()["focus"]) == [
        [0, "none", []],
        [2, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7]"]],
        [5, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 7, waiting]"]],
        [7, "qa(y_tb, 0)", ["qa(y_tb, 0) [plan 9]"]],
    ]
