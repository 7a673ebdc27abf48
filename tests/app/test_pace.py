"""Watch pace (app/runs/pace.py): a cap on steps per second, read from the log as it changes."""

from __future__ import annotations

import os
import time

import pytest

from app import db as runlog
from app.db import RunLog
from app.runs.loop import RunConfig
from app.runs.pace import READ_EVERY, Pacer, check_pace
from app.runs.record import WRITE_EVERY, SceneRecorder, scene_range
from app.runs.worker import WorkerSpec, start_worker


class Clock:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.slept.append(round(seconds, 6))
        self.now += seconds


def test_a_pace_spaces_the_steps_and_a_change_is_taken_at_the_next_look():
    clock = Clock()
    paces = iter([20.0, None])
    pacer = Pacer(lambda: next(paces), clock=clock, sleep=clock.sleep)
    for _ in range(4):
        pacer.wait()
    assert clock.slept == [0.05, 0.05, 0.05]
    clock.now += READ_EVERY  # time for a look at the log: unlimited now
    clock.slept.clear()
    for _ in range(5):
        pacer.wait()
    assert clock.slept == [] and pacer.pace is None


def test_pace_values():
    assert check_pace(None) is None
    assert check_pace(0) is None
    assert check_pace(20) == 20.0
    with pytest.raises(ValueError, match="pace must be between 0 and 1e\\+06"):
        check_pace(-1)


def test_a_paced_run_writes_its_record_each_second_between_log_intervals(tmp_path, wait_for):
    path = tmp_path / "qlap.db"
    config = RunConfig(steps=10_000_000, evaluate_every=None, checkpoint_every=None)
    log = RunLog(path)
    run_id = log.create_run(config.to_dict())
    log.update_run(run_id, pace=100.0)
    log.close()
    # no log interval for 1 000 000 steps (hours at this pace): only the record's own writes
    spec = WorkerSpec(run_id, str(path), config, log_every=1_000_000, parent_pid=os.getpid())
    process, stop_event, _ = start_worker(spec)

    def recorded():
        database = runlog.connect(path, readonly=True)
        try:
            return scene_range(database, run_id)
        finally:
            database.close()

    try:
        first = wait_for(recorded, timeout=60)
        assert first[0] == 0
        wait_for(lambda: recorded()[1] > first[1], timeout=60)  # and again a second later
    finally:
        stop_event.set()
        process.join(30)
    assert not process.is_alive()


def test_the_record_is_due_a_second_after_its_last_write():
    recorder = SceneRecorder(run_id=1)
    before = time.monotonic()
    recorder.take_rows()
    after = time.monotonic()
    assert not recorder.due(now=before)
    assert recorder.due(now=after + WRITE_EVERY)
