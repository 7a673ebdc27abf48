"""One browser tab's timeline in the 3D view: its own run, step, speed and scene handles.

Each viser client (a tab; a reload is a new client) gets a :class:`Timeline`: GUI controls made
with ``client.gui`` (run picker, step slider, play/pause, speed with the rate it really keeps
up, go to step, follow live, landmarks) and the moving bodies in ``client.scene``, so two tabs
on two runs never disturb each other.  The GUI's callbacks only note what was asked; one thread
per client reads the record from SQLite (its own connection) and draws.  A finished run opens at
its last step and is not read again; a live one follows: the newest recorded step is read every
:data:`LIVE_EVERY` seconds and shown within about a second of the worker writing it.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from app import db as runlog
from app.schema import ACTIVE_STATUSES, connect
from app.view.draw import CAMERA_LOOK_AT, CAMERA_POSITION, Bodies, Frame
from app.view.frames import RunRecord

REAL_TIME = 20.0
"""Steps per second of the paper's real time (one step is 0.05 s of simulated time)."""
SPEEDS = {
    "1× (real time, 20 steps/s)": REAL_TIME,
    "10× (200 steps/s)": 10 * REAL_TIME,
    "100× (2 000 steps/s)": 100 * REAL_TIME,
    "as fast as it ran": None,
}
FPS = 30.0
"""Most frames a second sent to one client."""
LIVE_EVERY = 0.2
"""Seconds between reads of a live run's newest recorded step."""
RUNS_EVERY = 3.0
"""Seconds between reads of the run list (for the picker)."""
CATCH_UP = 0.25
"""Following live, a gap to the newest step is closed within about this many seconds."""
TEXT_EVERY = 0.2
"""Seconds between updates of the text under the slider while playing."""
MOST_RUNS = 200
"""Runs offered in the picker (newest first)."""


def run_label(run: Mapping[str, Any]) -> str:
    name = run.get("name") or f"seed {run.get('config', {}).get('seed', '?')}"
    return f"run {run['id']}: {name}"


def exploring_text(action: str | None) -> str:
    return "motor babble" if not action or action in ("babble", "none") else action


def step_text(frame: Frame) -> str:
    stack = " → ".join(frame.stack) if frame.stack else "(empty: babbling)"
    block = "on the floor (bang)" if frame.bang else "new" if frame.new_block else "on the table"
    return (
        f"**step** {frame.step:,}  \n"
        f"**exploring** {exploring_text(frame.exploration)}  \n"
        f"**plan stack** {stack}  \n"
        f"**block** {block} at x {frame.x:.3f}, y {frame.y:.3f}, z {frame.z:.3f}  \n"
        f"**hand** at x {frame.hand_x:.3f}, y {frame.hand_y:.3f}"
    )


class Timeline:
    """The timeline of one client; :meth:`close` ends its thread."""

    def __init__(
        self,
        client: Any,
        db_path: str,
        geometry: Mapping[str, Any],
        run_id: int | None = None,
        step: int | None = None,
        on_close: Callable[[Timeline], None] | None = None,
    ):
        self.client = client
        self.db_path = db_path
        self.geometry = geometry
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._closed = threading.Event()
        self._asked_run = run_id
        self._asked_step = step
        self._asked_play: bool | None = None
        self._asked_follow: bool | None = None
        self.run: dict[str, Any] | None = None
        self.record: RunRecord | None = None
        self.step: int | None = None
        self.position = 0.0
        self.playing = False
        self.follow = False
        self.speed_name = next(iter(SPEEDS))
        self.landmarks_on = True
        self.planes = 0
        self._labels: dict[str, int] = {}
        self._shown: deque[tuple[float, int]] = deque(maxlen=64)
        self._on_close = on_close
        self._thread = threading.Thread(target=self._main, name="qlap-view-client", daemon=True)
        self._thread.start()

    # --- the GUI (callbacks run in viser's threads: they only note what was asked) ------------

    def _build_gui(self) -> None:
        gui = self.client.gui
        gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        gui.main_panel.dock_right()
        self.picker = gui.add_dropdown("run", ["(no runs yet)"], hint="the run to watch")
        self.status = gui.add_markdown("")
        self.slider = gui.add_slider("step", 0, 1, 1, 0, hint="drag to any recorded step")
        self.play = gui.add_button("▶ play", hint="play from the shown step at the chosen speed")
        self.speed = gui.add_dropdown("speed", list(SPEEDS), initial_value=self.speed_name)
        self.rate_text = gui.add_markdown("")
        self.goto = gui.add_number("go to step", 0, min=0, step=1)
        self.go = gui.add_button("go", hint="show the step typed above")
        self.follow_box = gui.add_checkbox("follow live", False, hint="play on to the newest step")
        self.landmark_box = gui.add_checkbox(
            "landmarks",
            True,
            hint="faint planes: blue where the hand's side meets a landmark of x_rl, x_lr, y_tb; "
            "orange where the block's side meets one of e_l, e_r, e_t",
        )
        self.text = gui.add_markdown("")

        def user(event: Any) -> bool:
            return event.client is not None

        @self.picker.on_update
        def _(event: Any) -> None:
            if user(event) and self.picker.value in self._labels:
                self._ask(run=self._labels[self.picker.value])

        @self.slider.on_update
        def _(event: Any) -> None:
            if user(event):
                self._ask(step=int(self.slider.value), follow=False)

        @self.play.on_click
        def _(event: Any) -> None:
            self._ask(play=not self.playing)

        @self.speed.on_update
        def _(event: Any) -> None:
            if user(event):
                self.speed_name = self.speed.value
                self._wake.set()

        @self.go.on_click
        def _(event: Any) -> None:
            self._ask(step=int(self.goto.value), follow=False)

        @self.follow_box.on_update
        def _(event: Any) -> None:
            if user(event):
                self._ask(follow=bool(self.follow_box.value))

        @self.landmark_box.on_update
        def _(event: Any) -> None:
            if user(event):
                self.landmarks_on = bool(self.landmark_box.value)
                self._ask(step=self.step)

    def _ask(self, run=None, step=None, play=None, follow=None) -> None:
        with self._lock:
            if run is not None:
                self._asked_run = run
            if step is not None:
                self._asked_step = step
            if play is not None:
                self._asked_play = play
            if follow is not None:
                self._asked_follow = follow
        self._wake.set()

    def close(self) -> None:
        self._closed.set()
        self._wake.set()

    # --- the client's thread ------------------------------------------------------------------

    def _main(self) -> None:
        db = connect(self.db_path, readonly=True)
        try:
            self._build_gui()
            self.client.camera.position = CAMERA_POSITION
            self.client.camera.look_at = CAMERA_LOOK_AT
            self.bodies = Bodies(self.client.scene, self.geometry)
            self._loop(db)
        except Exception:  # a client gone mid-frame: nothing to show it any more
            if not self._closed.is_set():
                raise
        finally:
            db.close()
            if self._on_close is not None:
                self._on_close(self)

    def _loop(self, db: Any) -> None:
        runs_read = live_read = text_shown = 0.0
        last_tick = time.monotonic()
        while not self._closed.is_set():
            now = time.monotonic()
            if now - runs_read >= RUNS_EVERY:
                self._read_runs(db)
                runs_read = now
            self._take_asked(db)
            live = self.run is not None and self.run["status"] in ACTIVE_STATUSES
            if self.record is not None and live and now - live_read >= LIVE_EVERY:
                self._refresh_live(db)
                live_read = now
            elapsed, last_tick = now - last_tick, now
            if self.record is not None and (self.playing or self.follow):
                self._advance(elapsed)
            if self.record is not None and now - text_shown >= TEXT_EVERY:
                self._show_rate(now)
                text_shown = now
            moving = self.playing or self.follow
            self._wake.wait(1 / FPS if moving else 1.0)
            self._wake.clear()

    def _read_runs(self, db: Any) -> None:
        runs = runlog.list_runs(db)[:MOST_RUNS]
        labels = {run_label(run): run["id"] for run in runs}
        if labels and list(labels) != list(self._labels):
            self._labels = labels
            self.picker.options = list(labels)
            if self.run is not None:
                self.picker.value = run_label(self.run)
        if self.run is None and self._asked_run is None and runs:
            self._ask(run=runs[0]["id"])
        if self.run is not None:
            now = next((run for run in runs if run["id"] == self.run["id"]), None)
            if now is not None and now["status"] != self.run["status"]:
                self.run = now
                self._show_status()

    def _take_asked(self, db: Any) -> None:
        with self._lock:
            run, self._asked_run = self._asked_run, None
            step, self._asked_step = self._asked_step, None
            play, self._asked_play = self._asked_play, None
            follow, self._asked_follow = self._asked_follow, None
        if run is not None:
            self._open(db, run, step)
            step = None
        if follow is not None:
            self._set_follow(follow)
        if step is not None and self.record is not None:
            self._show(step)
            self.position = float(self.step if self.step is not None else step)
        if play is not None:
            self._set_playing(play)

    def _open(self, db: Any, run_id: int, step: int | None) -> None:
        try:
            self.run = runlog.get_run(db, run_id)
        except runlog.RunNotFound:
            self.status.content = f"run {run_id} does not exist"
            return
        self.record = RunRecord(db, run_id)
        if run_label(self.run) in self._labels:
            self.picker.value = run_label(self.run)
        self._set_playing(False)
        live = self.run["status"] in ACTIVE_STATUSES
        self._set_follow(live and step is None)
        self._show_status()
        if self.record.last is not None:
            self._show(self.record.last if step is None else step)
            self.position = float(self.step or 0)
        else:
            self.text.content = ""

    def _show_status(self) -> None:
        run, record = self.run, self.record
        if run is None or record is None:
            return
        if record.last is None:
            span = (
                "nothing recorded yet"
                if run["status"] in ACTIVE_STATUSES
                else "no recorded scene (logged before runs recorded one)"
            )
        else:
            span = f"recorded steps {record.first:,}–{record.last:,}"
        following = " · following live" if self.follow else ""
        self.status.content = f"**{run_label(run)}**, {run['status']}; {span}{following}"

    def _refresh_live(self, db: Any) -> None:
        record = self.record
        if record is None:
            return
        before = record.last
        record.refresh()
        first, last = record.first, record.last
        if last != before and first is not None and last is not None:
            self.slider.min = first
            self.slider.max = max(last, first + 1)
            self._show_status()
            if before is None and self.follow:
                self.position = float(last)

    def _set_playing(self, playing: bool) -> None:
        record = self.record
        if playing and record is not None and record.last is not None:
            first = record.first
            if (
                self.step is not None
                and self.step >= record.last
                and not self.follow
                and first is not None
            ):
                self._show(first)
            self.position = float(self.step or 0)
        self.playing = playing and record is not None
        self.play.label = "❚❚ pause" if self.playing else "▶ play"

    def _set_follow(self, follow: bool) -> None:
        changed = follow != self.follow
        self.follow = follow
        if self.follow_box.value != follow:
            self.follow_box.value = follow
        if changed:
            self._show_status()
        if follow and self.record is not None and self.record.last is not None:
            self.position = float(max(self.position, self.step or 0))

    def rate(self) -> float:
        """Steps per second of the chosen speed (as fast as it ran: the run's own rate there)."""
        chosen = SPEEDS.get(self.speed_name)
        if chosen is not None:
            return chosen
        return self.record.speed(self.step or 0) if self.record is not None else REAL_TIME

    def _advance(self, elapsed: float) -> None:
        record = self.record
        if record is None or record.last is None:
            return
        speed = self.rate()
        if self.follow:
            speed = max(speed, (record.last - self.position) / CATCH_UP)
        self.position = min(float(record.last), self.position + speed * elapsed)
        if int(self.position) != self.step:
            self._show(int(self.position))
        if self.position >= record.last and not self.follow and self.playing:
            self._set_playing(False)

    def _show(self, step: int) -> None:
        record = self.record
        frame = record.nearest(step) if record is not None else None
        if record is None or frame is None or record.first is None or record.last is None:
            return
        landmarks = record.landmarks(frame.step) if self.landmarks_on else None
        with self.client.atomic():
            self.planes = self.bodies.show(frame, landmarks)
        first, last = record.first, record.last
        if (self.slider.min, self.slider.max) != (first, max(last, first + 1)):
            self.slider.min, self.slider.max = first, max(last, first + 1)
        self.slider.value = frame.step
        self.step = frame.step
        self.frame = frame
        self._shown.append((time.monotonic(), frame.step))
        if not (self.playing or self.follow):
            self.text.content = step_text(frame)

    def _show_rate(self, now: float) -> None:
        """The steps per second the view really showed over the last second, beside the asked."""
        if self.step is not None and (self.playing or self.follow):
            self.text.content = step_text(self.frame)
        recent = [(t, s) for t, s in self._shown if now - t <= 1.0]
        moving = self.playing or self.follow
        if not moving or len(recent) < 2 or recent[-1][0] == recent[0][0]:
            self.rate_text.content = f"speed asked: {self.rate():,.0f} steps/s" + (
                "" if moving else " (paused)"
            )
            return
        shown = (recent[-1][1] - recent[0][1]) / (recent[-1][0] - recent[0][0])
        frames = (len(recent) - 1) / (recent[-1][0] - recent[0][0])
        self.rate_text.content = (
            f"speed asked: {self.rate():,.0f} steps/s; **showing {shown:,.0f} steps/s** "
            f"({frames:.0f} frames/s)"
        )
