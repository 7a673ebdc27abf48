"""Checkpoints as ``path.json`` plus ``path.npz``: no pickle (docs/design.md).

The JSON part must be strict JSON (no ``NaN``/``Infinity``: :class:`qlap.events.Event` writes
infinities as strings); the arrays go to a compressed ``.npz`` loaded with ``allow_pickle=False``
(the DBNs' count arrays are mostly zeros: an agent at 150 000 steps is 10 MB instead of 83 MB,
saved in 0.7 s and loaded in 0.9 s).  Both
files are written to temporary names and renamed, so a crash never leaves half a checkpoint.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np


class CheckpointError(ValueError):
    """A checkpoint is missing, incomplete or of another version."""


def checkpoint_paths(path: str | Path) -> tuple[Path, Path]:
    """The JSON and ``.npz`` files of checkpoint ``path`` (with or without a suffix)."""
    base = Path(path)
    if base.suffix in (".json", ".npz"):
        base = base.with_suffix("")
    return base.with_name(base.name + ".json"), base.with_name(base.name + ".npz")


def write_checkpoint(path: str | Path, data: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write ``data`` (strict JSON) and ``arrays`` atomically next to each other."""
    json_path, npz_path = checkpoint_paths(path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    npz_tmp = npz_path.with_name(npz_path.name + ".tmp.npz")
    with open(npz_tmp, "wb") as handle:
        named: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
        np.savez_compressed(handle, **named)
    json_tmp = json_path.with_name(json_path.name + ".tmp")
    json_tmp.write_text(text, encoding="utf-8")
    os.replace(npz_tmp, npz_path)
    os.replace(json_tmp, json_path)


def read_checkpoint(path: str | Path, version: int) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a checkpoint written by :func:`write_checkpoint`; check its ``version``."""
    json_path, npz_path = checkpoint_paths(path)
    if not json_path.exists() or not npz_path.exists():
        raise CheckpointError(f"no checkpoint at {json_path.with_suffix('')} (.json and .npz)")
    data = json.loads(json_path.read_text(encoding="utf-8"))
    if data.get("version") != version:
        raise CheckpointError(
            f"checkpoint {json_path} has version {data.get('version')!r}, expected {version}"
        )
    with np.load(npz_path, allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    return data, arrays


def latest_checkpoint(directory: str | Path, prefix: str = "step-") -> Path | None:
    """The checkpoint in ``directory`` named ``prefix<step>`` with the largest step, if any."""
    folder = Path(directory)
    if not folder.is_dir():
        return None
    best: tuple[int, Path] | None = None
    for json_path in folder.glob(f"{prefix}*.json"):
        step_text = json_path.stem[len(prefix) :]
        if not step_text.isdigit() or not json_path.with_suffix(".npz").exists():
            continue
        if best is None or int(step_text) > best[0]:
            best = (int(step_text), json_path.with_suffix(""))
    return None if best is None else best[1]
