"""The viser 3D view (app/runs/view.py): bodies mirrored, frames throttled, offline page."""

from __future__ import annotations

import time
import urllib.request

import pytest

from app.runs.view import View, focus_text, wxyz_from_xyzw
from sim.world import World


@pytest.fixture
def world():
    world = World(seed=0)
    world.reset(seed=0)
    yield world
    world.close()


def test_rotation_convention_is_converted_once():
    assert wxyz_from_xyzw((0.1, 0.2, 0.3, 0.9)) == (0.9, 0.1, 0.2, 0.3)


def test_view_mirrors_every_body_and_serves_its_page(world):
    view = View(world, fps=30)
    try:
        assert set(view._handles) == {"floor", "table", "block", "hand"}
        assert view.url == f"http://127.0.0.1:{view.port}"
        page = urllib.request.urlopen(view.url, timeout=10).read()
        assert b"<html" in page.lower()
        reading = world.step({"u_x": 1.0, "u_y": 0.0})
        assert view.update(world, reading, {"step": 1, "plan_stack": []})
        hand = world.poses()["hand"][0]
        assert tuple(view._handles["hand"].position) == pytest.approx(hand)
    finally:
        view.close()
        view.close()


def test_frames_are_throttled_to_the_frame_rate(world):
    view = View(world, fps=20)
    try:
        start = time.monotonic()
        while time.monotonic() - start < 0.5:
            view.update(world, world.step({"u_x": 0.5, "u_y": 0.5}), {})
        assert 8 <= view.frames <= 11
    finally:
        view.close()


def test_block_turns_yellow_on_bang_and_hand_green_in_a_plan(world):
    view = View(world, fps=1000)
    try:
        view.update(world, {"bang": 1.0}, {"plan_stack": ["x_rl→(0, +∞)"]})
        assert tuple(view._handles["block"].color) == (250, 200, 20)
        assert tuple(view._handles["hand"].color) == (40, 170, 80)
    finally:
        view.close()


def test_focus_text_names_action_and_plan_stack():
    text = focus_text(
        {"step": 12345, "exploration_action": "bang→1", "plan_stack": ["bang→1", "x_rl→(0, +∞)"]}
    )
    assert text == (
        "**step** 12,345\n\n**exploring** bang→1\n\n**plan stack** bang→1 → x_rl→(0, +∞)"
    )
    assert "motor babble" in focus_text({})
