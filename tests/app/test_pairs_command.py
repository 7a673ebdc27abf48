"""`qlap pairs`: a saved agent's pair statistics judged by the rules of §3."""

import json

import pytest

from app.cli import main


@pytest.fixture
def checkpoints(saved_run):
    return saved_run


def test_pairs_json_for_a_consequent(checkpoints, capsys):
    capsys.readouterr()
    code = main(["pairs", str(checkpoints), "--consequent", "h_x'->+", "--top", "3", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["step"] == 6000 and data["checkpoint"].endswith("step-6000")
    # first a pair seen once (P 1.00), then the motor's (P 0.97 over 123)
    once, motor = data["pairs"][:2]
    assert (once["n_antecedent"], once["n_pair"], once["probability"]) == (1, 1, 1.0)
    assert (motor["antecedent"], motor["consequent"]) == ("u_x→(0, +∞)", "h_x'→+")
    assert (motor["n_antecedent"], motor["n_pair"]) == (123, 119)
    assert motor["blockers"] == ["the DBN exists"]
    assert motor["dbn"]["text"] == "DBN#0⟨∅ : u_x→(0, +∞) ⇒ h_x'→+⟩"
    assert len(data["pairs"]) == 3 and data["pairs_found"] == 33
    assert all(p["consequent"] == "h_x'→+" for p in data["pairs"])
    probabilities = [p["probability"] for p in data["pairs"]]
    assert probabilities == sorted(probabilities, reverse=True)


def test_pairs_text_follows_restriction_1_to_the_best_predictor(checkpoints, capsys):
    capsys.readouterr()
    assert (
        main(
            ["pairs", str(checkpoints / "step-6000.json"), "--antecedent", "h_x'→+", "--top", "50"]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert out.startswith("pairs of the agent at step 6000")
    assert "a pair becomes a DBN with n(E1) ≥ 25, n(E1 ∧ soon E2) ≥ 5" in out
    # h_x'→+ is predicted by the motor DBN, so restriction 1 never blocks its pairs
    assert "restriction 1" not in out
    assert main(["pairs", str(checkpoints), "--consequent", "qa(h_x', (0, +∞))"]) == 0
    out = capsys.readouterr().out
    assert "u_x→(0, +∞) ⇒ h_x'→+  n(E1) " in out
    assert "the DBN exists: DBN#0⟨∅ : u_x→(0, +∞) ⇒ h_x'→+⟩ brel 0.9" in out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ([], "give --consequent or --antecedent (or both)"),
        (["--consequent", ""], "give --consequent or --antecedent (or both)"),
        # no bang→0: a new block's readings make no events (docs/design.md, *The world*)
        (["--consequent", "bang->2"], "has no event 'bang->2'; its events on bang: bang→1"),
        (["--antecedent", "foo->1"], "it has no variable 'foo'; its variables: u_x, u_y, h_x,"),
        (["--consequent", "bang→1", "--top", "0"], "--top must be at least 1, not 0"),
        (["--consequent", "bang→1", "--min-successes", "-1"], "--min-successes must be 0 or more"),
    ],
)
def test_bad_input_is_one_line(checkpoints, capsys, extra, message):
    capsys.readouterr()
    assert main(["pairs", str(checkpoints), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_folder_without_checkpoints_is_named(tmp_path, capsys):
    assert main(["pairs", str(tmp_path), "--consequent", "bang→1"]) == 2
    assert f"no checkpoint (step-<N>.json and .npz) in {tmp_path}" in capsys.readouterr().err
