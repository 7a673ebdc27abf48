"""The checkpoint store (app/studies/store.py) and the one-writer log sink (app/studies/sink.py)."""

from __future__ import annotations

import json
import os
import queue
from pathlib import Path

import pytest

from app import db
from app.studies.sink import LogClient, Sink
from app.studies.store import CheckpointStore, StoreError


def _checkpoint(folder: Path, step: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"step-{step}.json").write_text(json.dumps({"t": step}))
    (folder / f"step-{step}.npz").write_bytes(b"arrays")
    (folder / "runloop.json").write_text(json.dumps({"t": step}))


def test_a_local_store_is_used_in_place_and_keeps_the_acknowledged_checkpoints(tmp_path):
    store = CheckpointStore(tmp_path)
    folder, resume = store.prepare(7)
    assert (folder, resume) == (tmp_path / "run-7", False)
    for step in (500, 1000, 1500):
        _checkpoint(folder, step)
    assert store.steps(7) == [500, 1000, 1500]
    store.acknowledge(7, 1000, keep=1)
    # 500 is pruned; 1500 is newer than what the log has caught up with, and stays for now
    assert (store.acknowledged(7), store.steps(7)) == (1000, [1000, 1500])
    # a restarted agent continues from the acknowledged one: the newer one goes
    assert store.prepare(7) == (folder, True)
    assert store.steps(7) == [1000]
    store.delete_run(7)
    assert store.steps(7) == [] and store.acknowledged(7) is None


def test_without_an_acknowledged_checkpoint_an_agent_starts_afresh(tmp_path):
    store = CheckpointStore(f"file://{tmp_path}")
    _checkpoint(tmp_path / "run-1", 500)
    assert store.prepare(1) == (tmp_path / "run-1", False)
    assert store.steps(1) == []


def test_a_remote_store_is_copied_to_and_from_the_agents_folder(tmp_path):
    pytest.importorskip("fsspec")
    store = CheckpointStore("memory://qlap-test-store")
    folder, resume = store.prepare(3)
    assert not resume and folder.is_dir() and folder.parent != tmp_path
    _checkpoint(folder, 500)
    store.push(3, folder, 500)
    store.finish(3, folder)
    assert not folder.exists()
    assert store.steps(3) == [500] and store.acknowledged(3) is None
    store.acknowledge(3, 500)
    again, resume = store.prepare(3)
    assert resume and sorted(p.name for p in again.iterdir()) == [
        "runloop.json",
        "step-500.json",
        "step-500.npz",
    ]
    assert json.loads((again / "step-500.json").read_text()) == {"t": 500}
    store.finish(3, again)
    store.delete_run(3)
    assert store.steps(3) == []


def test_a_url_without_its_filesystem_is_a_named_error():
    with pytest.raises(StoreError, match="nosuchscheme://x"):
        CheckpointStore("nosuchscheme://x/y")


class _Channel:
    """A list standing in for a queue between processes."""

    def __init__(self):
        self.items: queue.Queue = queue.Queue()

    def put(self, batch):
        self.items.put(batch)

    def get_nowait(self):
        return self.items.get_nowait()


def test_the_agents_calls_reach_the_log_only_through_the_driver(tmp_path):
    path = tmp_path / "qlap.db"
    log = db.RunLog(path)
    run_id = log.create_run({"steps": 100}, name="a")
    channel = _Channel()
    store = CheckpointStore(tmp_path / "checkpoints")
    sink = Sink(log, channel, store, keep_checkpoints=1, local_pids=False)
    client = LogClient(channel)
    client.update_run(run_id, pid=123456, step=0)
    client.set_status(run_id, "running")
    client.update_run(run_id, step=50)
    _checkpoint(store.local_dir(run_id), 50)
    client.checkpoint(run_id, 50)
    client.end({"run_id": run_id, "status": "running"})
    with pytest.raises(AttributeError, match="no 'create_run'"):
        client.create_run({})
    # nothing is written until the driver drains
    assert db.get_run(log.db, run_id)["status"] == "created"
    sink.wait_for({run_id}, timeout=5.0)
    row = db.get_run(log.db, run_id)
    assert (row["status"], row["step"], row["pid"]) == ("running", 50, os.getpid())
    assert row["checkpoint"].endswith(f"run-{run_id}#50")
    assert store.acknowledged(run_id) == 50
    assert sink.outcomes == {run_id: {"run_id": run_id, "status": "running"}}
    log.close()
