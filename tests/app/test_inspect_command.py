"""`qlap inspect`: the model on the real world with babbling, as text or JSON."""

import json

from app.cli import main
from app.commands.inspect import FallWatch, babble, load_trace, record_trace
from qlap.params import Params


def test_inspect_json_on_the_world(capsys):
    assert main(["inspect", "--steps", "2000", "--seed", "3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["seed"], summary["steps"]) == (3, 2000)
    assert summary["landmarks"]["u_x"][0] == 0.0 or 0.0 in summary["landmarks"]["u_x"]
    assert set(summary["expectations"]) >= {
        "motor_to_hand_holds",
        "contact_holds",
        "block_dbn_holds",
        "edge_holds",
    }
    # made at 2000 and counted from the history at once (docs/algorithm.md §3), so 3 of the 15
    # already have a context: "u_x→− ⇒ h_y'→−" learned that it holds while u_y does
    assert len(summary["dbns"]) == 15 and all(d["trials"] > 0 for d in summary["dbns"])
    assert sorted(
        (d["antecedent"], d["consequent"], d["context"]) for d in summary["dbns"] if d["context"]
    ) == [
        ("u_x→(−∞, 0)", "h_y'→−", ["u_y"]),
        ("u_y→(0, +∞)", "h_y'→0", ["h_x'"]),
        ("u_y→(0, +∞)", "y_tb'→0", ["h_x'"]),
    ]
    assert any(
        d["antecedent"] == "u_x→(0, +∞)" and d["consequent"] == "h_x'→+" for d in summary["dbns"]
    )


def test_trace_replays_the_world_exactly(tmp_path, capsys):
    path = tmp_path / "trace.npz"
    record_trace(path, seed=1, steps=2000, params=Params())
    variables, readings, motors, names = load_trace(path)
    # 12 variables and the "replaced" flag of a new block's first reading
    assert (readings.shape, motors.shape, names) == ((2000, 13), (2000, 2), ["u_x", "u_y"])
    main(["inspect", "--steps", "2000", "--seed", "1", "--json"])
    live = json.loads(capsys.readouterr().out)
    main(["inspect", "--steps", "2000", "--trace", str(path), "--json"])
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["dbns"] == live["dbns"] and replayed["landmarks"] == live["landmarks"]


def test_bad_input_is_one_line(capsys):
    assert main(["inspect", "--steps", "10", "--set", "no_such=1"]) == 2
    assert "unknown parameter 'no_such'" in capsys.readouterr().err
    assert main(["inspect", "--steps", "0"]) == 2


def test_babble_holds_each_motor_on_its_own_timer():
    import numpy as np

    commands = babble(np.random.default_rng(0), ["u_x", "u_y"], Params())
    steps = [next(commands) for _ in range(400)]
    changes = {m: [t for t in range(1, 400) if steps[t][m] != steps[t - 1][m]] for m in steps[0]}
    assert changes["u_x"] != changes["u_y"]
    for times in changes.values():
        gaps = np.diff(times)
        assert gaps.min() >= 5 and gaps.max() <= 20


def test_fall_watch_reads_the_edge_the_block_is_over():
    watch = FallWatch()
    for z, e_t in [(7.0, 0.2), (7.0, -0.4), (6.95, -0.6), (5.0, -0.8)]:
        watch.see({"z_f": z, "e_l": 3.0, "e_r": 4.0, "e_t": e_t})
    assert watch.falls == [("e_t", -0.6)]
