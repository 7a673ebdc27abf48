"""A run's recorded scene as a ``.viser`` recording (docs/dashboard.md, *Export*).

:func:`export_viser` draws the run's record into a private viser server's scene (bound to
loopback, stopped at the end) through viser's scene serializer: the fixed bodies, then one frame
every ``every`` steps with a pause of ``every`` steps of real time (20 steps/s) between frames,
and a label above the table with the step, the exploration action and the plan stack.  viser's
client plays the file with ``?playbackPath=URL`` (it can also play it faster); GUI elements are
not recorded.
"""

from __future__ import annotations

from pathlib import Path

from app.runs.scene_geometry import geometry
from app.schema import connect
from app.view.draw import Bodies, Frame, add_fixed
from app.view.frames import RunRecord
from app.view.server import loopback_server, stop_quietly
from app.view.timeline import REAL_TIME, exploring_text

DEFAULT_EVERY = 10
"""Steps between the frames of a recording (2 frames a second of real time)."""
LABEL_EVERY = 500
"""Steps between updates of the label's step number (it also changes with the plan stack)."""


class NothingRecorded(ValueError):
    """The run has no recorded scene."""


def label_text(frame: Frame) -> str:
    stack = " → ".join(frame.stack) if frame.stack else "babbling"
    return f"step {frame.step:,} · {exploring_text(frame.exploration)} · {stack}"


def export_viser(db_path: str | Path, run_id: int, every: int = DEFAULT_EVERY) -> bytes:
    """The ``.viser`` bytes of run ``run_id``'s whole record, a frame every ``every`` steps."""
    if every < 1:
        raise ValueError("every must be at least 1")
    db = connect(db_path, readonly=True)
    server = None
    try:
        record = RunRecord(db, run_id)
        if record.first is None or record.last is None:
            raise NothingRecorded(f"run {run_id} has no recorded scene")
        server = loopback_server()
        shape = geometry()
        add_fixed(server.scene, shape)
        recording = server.get_scene_serializer()
        bodies = Bodies(server.scene, shape)
        label = None
        label_shown: tuple | None = None
        steps = list(range(record.first, record.last + 1, every))
        if steps[-1] != record.last:
            steps.append(record.last)
        for index, step in enumerate(steps):
            frame = record.nearest(step)
            if frame is None:
                continue
            bodies.show(frame, record.landmarks(frame.step))
            key = (frame.step // LABEL_EVERY, frame.exploration, frame.stack)
            if key != label_shown:
                if label is None:
                    label = server.scene.add_label(
                        "/run/text", label_text(frame), position=(0.0, 2.5, 12.5)
                    )
                else:
                    label.text = label_text(frame)
                label_shown = key
            if index + 1 < len(steps):
                recording.insert_sleep((steps[index + 1] - step) / REAL_TIME)
        return recording.serialize()
    finally:
        if server is not None:
            stop_quietly(server)
        db.close()
