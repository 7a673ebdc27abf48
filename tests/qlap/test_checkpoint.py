"""Checkpoints: JSON + .npz, no pickle, atomic, latest by step."""

import json

import numpy as np
import pytest

from qlap.checkpoint import (
    CheckpointError,
    checkpoint_paths,
    latest_checkpoint,
    read_checkpoint,
    write_checkpoint,
)


def test_round_trip_keeps_json_and_arrays(tmp_path):
    arrays = {"counts": np.arange(6, dtype=np.int64).reshape(2, 3), "x": np.array([0.5, -1.0])}
    write_checkpoint(tmp_path / "step-10", {"version": 1, "a": [1, "inf"]}, arrays)
    data, loaded = read_checkpoint(tmp_path / "step-10", version=1)
    assert data == {"version": 1, "a": [1, "inf"]}
    assert loaded["counts"].tolist() == [[0, 1, 2], [3, 4, 5]]
    assert loaded["x"].tolist() == [0.5, -1.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step-10.json", "step-10.npz"]


def test_refuses_nan_and_object_arrays(tmp_path):
    with pytest.raises(ValueError):
        write_checkpoint(tmp_path / "c", {"version": 1, "x": float("nan")}, {})
    write_checkpoint(tmp_path / "d", {"version": 1}, {"o": np.array([{"a": 1}], dtype=object)})
    with pytest.raises(ValueError):
        read_checkpoint(tmp_path / "d", version=1)


def test_missing_and_wrong_version_are_named_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        read_checkpoint(tmp_path / "nothing", version=1)
    write_checkpoint(tmp_path / "old", {"version": 0}, {})
    with pytest.raises(CheckpointError, match="version 0, expected 1"):
        read_checkpoint(tmp_path / "old", version=1)


def test_latest_checkpoint_by_step_number(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    for step in (9000, 10000, 200):
        write_checkpoint(tmp_path / f"step-{step}", {"version": 1}, {})
    (tmp_path / "step-99999.json").write_text(json.dumps({"version": 1}))  # no .npz: skipped
    assert latest_checkpoint(tmp_path) == tmp_path / "step-10000"
    assert checkpoint_paths(tmp_path / "step-1.json") == (
        tmp_path / "step-1.json",
        tmp_path / "step-1.npz",
    )
