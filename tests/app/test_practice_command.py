"""`qlap practice` (app/diagnostics/practice.py): how an agent spends its own steps."""

import json

from app.cli import main
from app.diagnostics.practice import _at_limit


def test_the_hand_is_at_a_limit_within_the_margin_of_either_reach():
    reach_x, reach_y = (-6.0, 6.0), (-1.5, 5.5)
    assert _at_limit({"h_x": 5.97, "h_y": 2.0}, reach_x, reach_y)
    assert _at_limit({"h_x": 0.0, "h_y": -1.48}, reach_x, reach_y)
    assert not _at_limit({"h_x": 5.9, "h_y": 5.4}, reach_x, reach_y)


def test_a_babbling_agent_has_no_own_steps_to_describe(capsys):
    # the first 20 000 steps are motor babbling: none of them is the agent's own
    assert main(["practice", "--seeds", "4", "--steps", "1200", "--since", "200", "--json"]) == 0
    [result] = json.loads(capsys.readouterr().out)
    assert (result["seed"], result["own_steps"], result["hand_at_limit"]) == (4, 0, 0.0)
    assert result["top_frame"] == {} and result["magnitude_waits"] == {}


def test_bad_options_are_named(capsys):
    assert main(["practice", "--seeds", "a,b"]) == 2
    assert "--seeds must be integers with commas, not 'a,b'" in capsys.readouterr().err
    assert main(["practice", "--steps", "100", "--since", "100"]) == 2
    assert "--since between 0 and --steps" in capsys.readouterr().err
