"""``qlap world`` and ``qlap bench world``: output, JSON, and bad input."""

from __future__ import annotations

import json

from app.cli import main


def test_world_prints_a_table_every_k_steps_and_a_summary(capsys) -> None:
    assert main(["world", "--steps", "60", "--every", "20", "--seed", "1"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split() == [
        "step",
        "u_x",
        "u_y",
        "h_x",
        "h_y",
        "x_rl",
        "x_lr",
        "y_tb",
        "z_f",
        "bang",
        "e_l",
        "e_r",
        "e_t",
    ]
    assert [line.split()[0] for line in lines[1:5]] == ["0", "20", "40", "60"]
    assert lines[5].startswith("60 steps, 0 blocks replaced (fell 0, out_of_reach 0)")


def test_world_json_is_machine_readable_and_honours_hidden(capsys) -> None:
    assert main(["world", "--steps", "30", "--every", "10", "--hidden", "bang,z_f", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    names = [v["name"] for v in result["variables"]]
    assert names == ["u_x", "u_y", "h_x", "h_y", "x_rl", "x_lr", "y_tb", "e_l", "e_r", "e_t"]
    assert [row["step"] for row in result["readings"]] == [0, 10, 20, 30]
    assert set(result["readings"][-1]) == {"step", *names}
    assert result["replacement_reasons"] == {"fell": 0, "out_of_reach": 0}


def test_world_same_seed_prints_the_same_readings(capsys) -> None:
    main(["world", "--steps", "50", "--seed", "4", "--json"])
    first = json.loads(capsys.readouterr().out)["readings"]
    main(["world", "--steps", "50", "--seed", "4", "--json"])
    assert json.loads(capsys.readouterr().out)["readings"] == first


def test_unknown_hidden_name_is_an_error_naming_the_valid_ones(capsys) -> None:
    assert main(["world", "--steps", "5", "--hidden", "bang,zf"]) == 2
    error = capsys.readouterr().err
    assert "unknown variable 'zf' in --hidden" in error
    assert "valid: h_x, h_y, x_rl, x_lr, y_tb, z_f, bang, e_l, e_r, e_t" in error


def test_bad_step_counts_are_errors(capsys) -> None:
    assert main(["world", "--steps", "0"]) == 2
    assert main(["world", "--every", "0"]) == 2
    assert main(["bench", "world", "--steps", "-1"]) == 2
    assert "--steps must be at least 1" in capsys.readouterr().err


def test_bench_world_reports_steps_per_second(capsys) -> None:
    assert main(["bench", "world", "--steps", "500", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["target"], result["steps"], result["substeps"]) == ("world", 500, 12)
    assert result["steps_per_second"] > 0 and result["physics_steps_per_second"] > 0


def test_bench_unknown_target_is_an_error(capsys) -> None:
    assert main(["bench", "planet"]) == 2
    assert "unknown target 'planet'; valid: world" in capsys.readouterr().err
