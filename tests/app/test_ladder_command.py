"""qlap ladder: each link of the chain, the world's truth (the agent's raw history) beside the
agent's DBNs, landmarks and actions."""

from __future__ import annotations

import json

import numpy as np

from app.cli import main
from app.diagnostics.ladder import _crossings, _followed, _onsets

LINKS = [
    "motor ⇒ hand (u_x ⇒ h_x'→+)",
    "motor ⇒ hand (u_y ⇒ h_y'→+)",
    "hand ⇒ contact (landmarks at the block's sides)",
    "contact ⇒ block moves right (e_r'→−)",
    "contact ⇒ block moves left (e_l'→−)",
    "contact ⇒ block moves far (e_t'→−)",
    "block moves ⇒ crosses the right edge (e_r → below 0)",
    "block moves ⇒ crosses the left edge (e_l → below 0)",
    "block moves ⇒ crosses the far edge (e_t → below 0)",
    "crosses an edge ⇒ falls (z_f'→−)",
    "falls ⇒ bang",
]


def test_crossings_onsets_and_followed_count_on_raw_readings() -> None:
    x = np.array([-1.0, -0.5, 0.5, 1.0, -1.0, 2.0])
    replaced = np.array([False, False, False, False, False, True])
    assert _crossings(x, 0.0, True, replaced).tolist() == [2]  # row 5 is a new block's
    assert _crossings(x, 0.0, False, replaced).tolist() == [4]
    assert _onsets(np.array([True, True, False, True, False])).tolist() == [3]
    assert _followed(np.array([0, 2, 7]), np.array([3]), 2, 9) == {
        "causes": 2,
        "followed": 1,
        "probability": 0.5,
    }  # row 7 has no whole window left


def test_ladder_of_a_saved_agent(saved_run, capsys) -> None:
    assert main(["ladder", str(saved_run), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    (agent,) = data["agents"]
    assert agent["step"] == 6000 and agent["history_steps"] == 6000
    assert [link["name"] for link in agent["links"]] == LINKS
    motor = agent["links"][0]
    assert motor["world"]["cause"] == "u_x set above 0"
    assert motor["world"]["causes"] > 50 and motor["world"]["probability"] > 0.8
    assert motor["agent"]["text"].endswith("⇒ h_x'→+⟩")
    landmarks = agent["links"][2]
    assert landmarks["world"]["true_levels"] == {"x_rl": [0.0], "x_lr": [0.0], "y_tb": [0.0, 1.8]}
    assert [row["true"] for row in landmarks["agent"]["y_tb"]["levels"]] == [0.0, 1.8]
    assert data["summary"][-1] == {"name": "qa(bang, 1) exists", "holds": 0, "agents": 1}
    assert main(["ladder", str(saved_run)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("ladder of ") and "[holds ] motor ⇒ hand (u_x ⇒ h_x'→+)" in text
    assert "qa(bang, 1): none" in text


def test_ladder_errors_name_the_problem(saved_run, capsys) -> None:
    assert main(["ladder"]) == 2
    assert "give checkpoints or --seeds" in capsys.readouterr().err
    assert main(["ladder", "--seeds", "a,b"]) == 2
    assert "--seeds takes comma-separated integers, not 'a,b'" in capsys.readouterr().err
    assert main(["ladder", str(saved_run), "--set", "epsilon=0.2"]) == 2
    assert "--set applies to fresh agents" in capsys.readouterr().err
    assert main(["ladder", "--seeds", "1", "--steps", "0"]) == 2
    assert "--steps must be at least 1, not 0" in capsys.readouterr().err
