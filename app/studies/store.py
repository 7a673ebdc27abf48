"""Where a study's agent checkpoints live: a local folder, or any fsspec URL (docs/design.md).

An agent checkpoints into a folder of its own machine (``RunLoop``'s ``step-<t>.json`` and
``.npz`` and ``runloop.json``); the store holds them per run under ``run-<id>/``, so a resumed
agent finds its checkpoint from any node. A local folder (the default) is used in place. A URL
(``s3://bucket/qlap``, ``gs://…``, ``file:///shared/qlap``, … through ``fsspec``) is copied to
and from: the agent works in a local folder, pushes each checkpoint, and fetches the one it
resumes from.

**Acknowledged checkpoints.** Only the study's driver writes the log, so an agent's rows reach
it a moment after the agent made them. A checkpoint counts once the driver has written every row
logged before it: the driver then writes ``acknowledged.json`` (its step) beside it and prunes
the older ones. An agent (re)started — after its node's worker died, or the study was resumed —
continues from the acknowledged checkpoint and drops any newer one, so the log and the agent
never disagree about what happened after it.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

ACKNOWLEDGED = "acknowledged.json"
LOOP_STATE = "runloop.json"


class StoreError(ValueError):
    """A checkpoint store that cannot be used (a URL scheme without fsspec, …)."""


def _step_of(name: str) -> int | None:
    stem, _, suffix = name.rpartition(".")
    if suffix not in ("json", "npz") or not stem.startswith("step-"):
        return None
    digits = stem[len("step-") :]
    return int(digits) if digits.isdigit() else None


class CheckpointStore:
    """The checkpoints of a study's runs under ``root`` (a folder path or an fsspec URL)."""

    def __init__(self, root: str | Path):
        self.root = str(root)
        if self.root.startswith("file://"):
            self._fs, self._base = None, self.root[len("file://") :]
        elif "://" in self.root:
            try:
                import fsspec
            except ImportError:
                raise StoreError(
                    f"the checkpoint store {self.root!r} needs fsspec: pip install 'qlap[ray]'"
                ) from None
            try:
                self._fs, self._base = fsspec.core.url_to_fs(self.root)
            except (ImportError, ValueError) as error:
                raise StoreError(f"the checkpoint store {self.root!r}: {error}") from None
        else:
            self._fs, self._base = None, str(Path(self.root))

    # --- paths ---------------------------------------------------------------------------

    def run_path(self, run_id: int) -> str:
        """Where run ``run_id``'s checkpoints are kept (a path, or the URL's path)."""
        return f"{self._base.rstrip('/')}/run-{run_id}"

    def local_dir(self, run_id: int) -> Path | None:
        """The folder an agent checkpoints into directly (None: a remote store, copied)."""
        return Path(self.run_path(run_id)) if self._fs is None else None

    def _list(self, run_id: int) -> list[str]:
        path = self.run_path(run_id)
        if self._fs is None:
            folder = Path(path)
            return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
        if not self._fs.exists(path):
            return []
        return sorted(Path(p).name for p in self._fs.ls(path, detail=False))

    def steps(self, run_id: int) -> list[int]:
        """The steps of run ``run_id``'s checkpoints in the store, oldest first."""
        names = set(self._list(run_id))
        found = {s for s in map(_step_of, names) if s is not None}
        return sorted(s for s in found if f"step-{s}.json" in names and f"step-{s}.npz" in names)

    # --- the driver's side ---------------------------------------------------------------

    def acknowledged(self, run_id: int) -> int | None:
        """The step of the run's acknowledged checkpoint (None: none yet)."""
        path = f"{self.run_path(run_id)}/{ACKNOWLEDGED}"
        try:
            if self._fs is None:
                text = Path(path).read_text(encoding="utf-8")
            else:
                with self._fs.open(path, "r") as handle:
                    text = handle.read()
        except (FileNotFoundError, OSError):
            return None
        return int(json.loads(text)["step"])

    def acknowledge(self, run_id: int, step: int, keep: int = 1) -> None:
        """The driver has written every row before checkpoint ``step``: mark it, and prune
        the older checkpoints to the newest ``keep`` (0 keeps all)."""
        text = json.dumps({"step": int(step)})
        path = f"{self.run_path(run_id)}/{ACKNOWLEDGED}"
        if self._fs is None:
            target = Path(path)
            target.parent.mkdir(parents=True, exist_ok=True)
            temporary = target.with_name(ACKNOWLEDGED + ".tmp")
            temporary.write_text(text, encoding="utf-8")
            temporary.replace(target)
        else:
            with self._fs.open(path, "w") as handle:
                handle.write(text)
        if keep > 0:
            older = [s for s in self.steps(run_id) if s <= step]
            for old in older[:-keep]:
                self._remove(run_id, old)

    def _remove(self, run_id: int, step: int) -> None:
        for suffix in (".json", ".npz"):
            path = f"{self.run_path(run_id)}/step-{step}{suffix}"
            if self._fs is None:
                Path(path).unlink(missing_ok=True)
            elif self._fs.exists(path):
                self._fs.rm(path)

    def delete_run(self, run_id: int) -> None:
        """Remove everything of run ``run_id``."""
        path = self.run_path(run_id)
        if self._fs is None:
            shutil.rmtree(path, ignore_errors=True)
        elif self._fs.exists(path):
            self._fs.rm(path, recursive=True)

    # --- the agent's side ----------------------------------------------------------------

    def prepare(self, run_id: int) -> tuple[Path, bool]:
        """The folder the agent of run ``run_id`` checkpoints into, and whether it resumes.

        Checkpoints newer than the acknowledged one are dropped; a remote store's acknowledged
        checkpoint (with the loop's state) is fetched into a fresh local folder."""
        step = self.acknowledged(run_id)
        for newer in self.steps(run_id):
            if step is None or newer > step:
                self._remove(run_id, newer)
        local = self.local_dir(run_id)
        if local is not None:
            local.mkdir(parents=True, exist_ok=True)
            return local, step is not None
        folder = Path(tempfile.mkdtemp(prefix=f"qlap-run-{run_id}-"))
        if step is None:
            return folder, False
        fs = self._fs
        assert fs is not None, "a store without a local folder is remote"
        for name in (f"step-{step}.json", f"step-{step}.npz", LOOP_STATE):
            remote = f"{self.run_path(run_id)}/{name}"
            if fs.exists(remote):
                fs.get(remote, str(folder / name))
        return folder, True

    def push(self, run_id: int, folder: Path, step: int) -> None:
        """Copy the checkpoint of ``step`` (and the loop's state) from the agent's folder to a
        remote store; a local store is the folder itself."""
        if self._fs is None:
            return
        self._fs.makedirs(self.run_path(run_id), exist_ok=True)
        for name in (f"step-{step}.json", f"step-{step}.npz", LOOP_STATE):
            if (folder / name).exists():
                self._fs.put(str(folder / name), f"{self.run_path(run_id)}/{name}")

    def finish(self, run_id: int, folder: Path) -> None:
        """The agent is done with its local folder (a remote store's copy is removed)."""
        if self._fs is not None:
            shutil.rmtree(folder, ignore_errors=True)
