"""The 3D view's server side (app/view/, app/api/view.py): the websocket proxy's guard, the
.viser export, the scene's geometry and the record reader.  No browser here."""

from __future__ import annotations

import asyncio

import httpx
import msgspec
import numpy as np
import pytest
import viser
import websockets
import zstandard
from starlette.datastructures import Headers

from app.api.view import websocket_refusal
from app.db import RunLog
from app.runs.record import FIELDS, encode_focus, encode_poses
from app.runs.scene_geometry import geometry
from app.schema import connect
from app.view.draw import Frame, elbow, landmark_planes, moving_boxes, wxyz
from app.view.frames import RunRecord
from app.view.server import parse_target
from tests.app.test_run_log import SNAPSHOT

PROTOCOL = f"viser-v{viser.__version__}"


def recorded_run(settings, steps: int = 40, status: str = "finished") -> int:
    """A run whose record has ``steps`` steps: the block moves 0.1 in x each step from 20 on,
    the agent babbles until step 30, then follows a plan."""
    log = RunLog(settings.db_path)
    run_id = log.create_run({"steps": steps}, name="recorded")
    rows = []
    for step in range(steps):
        x = -1.0 + 0.1 * max(0, step - 20)
        rows.append((0.5, 1.0, x, 2.0, 7.5, 0, 0, 0, 1, 2.0, 2 if step == 0 else 0))
    focus = [[0, "babble", []], [30, "qa(x_rl, 0)", ["qa(x_rl, 0) [plan 3]"]]]
    log.log_scene(
        [
            {
                "run_id": run_id,
                "start": 0,
                "count": steps,
                "poses": encode_poses(np.array(rows, dtype=np.float32)),
                "focus": encode_focus(focus),
            }
        ]
    )
    log.log_metrics(run_id, {**SNAPSHOT, "step": 0, "landmarks": {"x_rl": [0.0], "e_r": [1.5]}})
    log.log_step(run_id, steps)
    log.flush()
    log.set_status(run_id, status)
    log.close()
    return run_id


def test_the_upstream_path_names_the_run_and_step():
    assert parse_target("/5") == (5, None)
    assert parse_target("/5/23000") == (5, 23000)
    assert parse_target("/") == (None, None)
    assert parse_target("/0") == (None, None)
    assert parse_target("/x/3") == (None, None)


def test_the_record_reads_frames_focus_and_landmarks(app_settings):
    run_id = recorded_run(app_settings)
    db = connect(app_settings.db_path, readonly=True)
    try:
        record = RunRecord(db, run_id)
        assert (record.first, record.last) == (0, 39)
        frame = record.frame(25)
        assert (frame.step, frame.x, frame.exploration, frame.stack) == (
            25,
            pytest.approx(-0.5),
            "babble",
            (),
        )
        assert record.frame(35).stack == ("qa(x_rl, 0) [plan 3]",)
        assert record.frame(0).new_block and not record.frame(1).new_block
        assert record.frame(40) is None
        assert record.nearest(10_000).step == 39
        assert record.landmarks(12) == {"x_rl": [0.0], "e_r": [1.5]}
    finally:
        db.close()


def test_the_scene_has_the_arm_reach_the_hand_with_links_of_one_length():
    shape = geometry()
    frame = Frame(25, 3.0, 4.0, 0.0, 2.0, 7.5, 0, 0, 0, 1, 2.0, 0, "babble", ())
    boxes = moving_boxes(shape, frame)
    assert set(boxes) == {"block", "hand", "upper_arm", "forearm"}
    shoulder = np.array(shape["shoulder"])
    hand = np.array([3.0, 4.0, shape["hand_height"]])
    bend = elbow(shoulder, hand, shape["arm_link"])
    assert np.linalg.norm(bend - shoulder) == pytest.approx(shape["arm_link"])
    assert np.linalg.norm(hand - bend) == pytest.approx(shape["arm_link"])
    assert boxes["upper_arm"].size[0] == pytest.approx(shape["arm_link"])
    assert wxyz((0.1, 0.2, 0.3, 0.9)) == (0.9, 0.1, 0.2, 0.3)
    # x_rl = 0 at the block's left side (x -1), e_r = 1.5 left of the table's right edge (5)
    planes = landmark_planes(shape, frame, {"x_rl": [0.0], "e_r": [1.5], "x_lr": [40.0]})
    assert [p.centre[0] for p in planes] == [pytest.approx(-1.0), pytest.approx(3.5)]


def test_a_finished_run_exports_a_viser_recording_that_parses(client, app_settings):
    run_id = recorded_run(app_settings)
    answer = client.get(f"/api/runs/{run_id}/export.viser", params={"every": 10})
    assert answer.status_code == 200, answer.text
    assert answer.headers["content-disposition"] == f'attachment; filename="run-{run_id}.viser"'
    recording = decode_recording(answer.content)
    assert recording["viserVersion"] == viser.__version__
    assert recording["durationSeconds"] == pytest.approx(39 / 20)  # 40 steps at real time
    names = [m.get("name") for _, m in recording["messages"]]
    assert {"/world/table", "/world/torso", "/run/block", "/run/forearm", "/run/text"} <= set(names)
    assert "/run/landmarks/0" in names
    # made at x -1 (step 0); moving from step 20 on, its position is sent again at 30 and 39
    moves = [
        m["position"]
        for _, m in recording["messages"]
        if m.get("name") == "/run/block" and m.get("type") == "SetPositionMessage"
    ]
    assert [round(p[0], 3) for p in moves] == [-1.0, 0.0, 0.9]


def decode_recording(data: bytes) -> dict:
    """A .viser file's contents: zstd around (msgpack length, msgpack, binary buffers)."""
    inner = zstandard.ZstdDecompressor().decompress(
        data[8:], max_output_size=int.from_bytes(data[:8], "little")
    )
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8 : 8 + length])


def test_qlap_export_writes_the_recording(app_settings, tmp_path, capsys):
    from app.cli import main

    run_id = recorded_run(app_settings)
    out = tmp_path / "run.viser"
    db = str(app_settings.db_path)
    assert main(["export", str(run_id), "--viser", "--db", db, "--out", str(out)]) == 0
    assert capsys.readouterr().out == (
        f"wrote {out} ({out.stat().st_size:,} bytes, a frame every 10 steps)\n"
    )
    assert decode_recording(out.read_bytes())["durationSeconds"] == pytest.approx(39 / 20)
    going = recorded_run(app_settings, status="running")
    assert main(["export", str(going), "--viser", "--db", db]) == 2
    assert capsys.readouterr().err == (
        f"qlap export: error: run {going} is still going: export it once it has ended\n"
    )


def test_a_going_run_or_an_unknown_one_is_not_exported(client, app_settings):
    going = recorded_run(app_settings, status="running")
    answer = client.get(f"/api/runs/{going}/export.viser")
    assert (answer.status_code, answer.json()) == (
        409,
        {"detail": "the run is still going: export it once it has ended"},
    )
    assert client.get("/api/runs/999/export.viser").status_code == 404
    assert client.get(f"/api/runs/{going}/export.viser", params={"every": 0}).status_code == 422


def _handshake(url: str, **headers) -> str:
    """The handshake's outcome: the subprotocol chosen, or the HTTP status it was refused with."""

    async def attempt() -> str:
        try:
            async with websockets.connect(
                url, subprotocols=[PROTOCOL], additional_headers=headers or None
            ) as socket:
                return socket.subprotocol
        except websockets.InvalidStatus as refusal:
            return str(refusal.response.status_code)

    return asyncio.run(attempt())


def test_the_view_s_websocket_passes_the_api_s_guard(app_settings, serve_app):
    from dataclasses import replace

    server = serve_app(replace(app_settings, token="s3cret"))
    socket = server.replace("http://", "ws://") + "/viser"
    assert _handshake(socket) == "403"  # no token
    assert _handshake(socket, Cookie="qlap_token=wrong") == "403"
    own = {"Cookie": "qlap_token=s3cret", "Origin": server}
    assert _handshake(socket, **own) == PROTOCOL
    assert _handshake(socket, **{**own, "Origin": "http://evil.example"}) == "403"
    assert _handshake(socket, **{**own, "Origin": "null"}) == "403"
    # a Host of another name (DNS rebinding) is refused like the API's
    evil = Headers({"host": "evil.example", "origin": "http://evil.example"})
    assert websocket_refusal(app_settings, evil, "ws") == "this Host is not allowed"
    page = httpx.get(server + "/viser/")  # viser's client itself: a static page
    assert page.status_code == 200 and "<script" in page.text


def test_without_a_token_only_the_origin_and_host_are_checked(app_settings, serve_app):
    server = serve_app(app_settings)
    socket = server.replace("http://", "ws://") + "/viser/1"
    assert _handshake(socket, Origin=server) == PROTOCOL
    assert _handshake(socket, Origin="http://127.0.0.1:1") == "403"  # another port: another site
    assert FIELDS[0] == "hand_x"
