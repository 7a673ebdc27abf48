"""`qlap probe`: a saved agent's frozen copy calls one action again and again, beside babbling."""

import json

import pytest

from app.cli import main


@pytest.fixture
def checkpoints(saved_run):
    return saved_run


def test_probe_json_of_the_latest_checkpoint(checkpoints, capsys):
    capsys.readouterr()
    code = main(
        [
            "probe",
            str(checkpoints),
            "--action",
            "qa(h_x', (0, +∞))",
            "--episodes",
            "6",
            "--steps",
            "30",
            "--json",
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["step"], data["action"], data["max_steps"]) == (6000, "qa(h_x', (0, +∞))", 30)
    assert data["checkpoint"].endswith("step-6000")
    assert [p["dbn"] for p in data["plans"]] == ["DBN#0⟨∅ : u_x→(0, +∞) ⇒ h_x'→+⟩"]
    # the hand is made to move right in five of the six episodes, babbling does it in three
    # (on the same babble stream: episode 3 starts with the hand moving right in both)
    assert data["goal_steps"] == [2, None, 1, 2, 1, 2] and data["calls"] == [4, 1, 1, 15, 10, 7]
    assert data["baseline_goal_steps"] == [20, None, 1, None, 10, None]
    assert len(data["labels"]) == len(data["baseline_labels"]) == 6


def test_probe_text_names_both_policies(checkpoints, capsys):
    capsys.readouterr()
    assert (
        main(
            [
                "probe",
                str(checkpoints / "step-6000.json"),
                "--action",
                "qa(h_x', (0, +∞))",
                "--episodes",
                "6",
                "--steps",
                "30",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "qa(h_x', (0, +∞)) of the agent at step 6000" in out
    assert "calling it: goal in 5/6 episodes" in out and "babbling  : goal in 3/6" in out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--action", "qa(bang, 1)"], "has no action 'qa(bang, 1)'; its actions: qa(h_x', "),
        (
            ["--action", "qa(h_x', 0)"],
            "no action \"qa(h_x', 0)\"; its actions on h_x': qa(h_x', (-∞, 0)), ",
        ),
        (["--episodes", "0"], "--episodes must be at least 1, not 0"),
        (["--steps", "-5"], "--steps must be at least 1, not -5"),
        (["--action", "qa(u_x, (0, +∞))"], "qa(u_x, (0, +∞)) is a motor action"),
    ],
)
def test_bad_input_is_one_line(checkpoints, capsys, extra, message):
    capsys.readouterr()
    assert main(["probe", str(checkpoints), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_folder_without_checkpoints_is_named(tmp_path, capsys):
    assert main(["probe", str(tmp_path)]) == 2
    assert f"no checkpoint (step-<N>.json and .npz) in {tmp_path}" in capsys.readouterr().err
