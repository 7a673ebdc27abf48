"""Settings from environment variables (app/settings.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app.settings import Settings, SettingsError


def test_defaults_without_environment():
    settings = Settings.from_env({})
    assert settings.db_path == Path("data/qlap.db")
    assert settings.data_dir == Path("data")
    assert settings.max_runs == (os.cpu_count() or 1)
    assert settings.log_every == 500
    assert settings.checkpoint_root == Path("data/checkpoints/qlap")


def test_every_variable_is_read():
    settings = Settings.from_env(
        {
            "QLAP_DB": "/tmp/x/runs.db",
            "QLAP_DATA": "/tmp/y",
            "QLAP_MAX_RUNS": "3",
            "QLAP_LOG_EVERY": "100",
            "QLAP_STOP_TIMEOUT": "4",
        }
    )
    assert settings.db_path == Path("/tmp/x/runs.db")
    assert settings.data_dir == Path("/tmp/y")
    assert (settings.max_runs, settings.log_every, settings.stop_timeout) == (3, 100, 4.0)


def test_checkpoints_go_beside_the_database_by_default():
    assert Settings.from_env({"QLAP_DB": "/tmp/x/runs.db"}).data_dir == Path("/tmp/x")
    assert Settings().with_db("/tmp/z/a.db").checkpoint_root == Path("/tmp/z/checkpoints/a")
    # Two logs in one folder keep apart checkpoints (their run ids repeat).
    assert Settings().with_db("/tmp/z/b.db").checkpoint_root == Path("/tmp/z/checkpoints/b")


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("QLAP_MAX_RUNS", "many", "QLAP_MAX_RUNS must be a whole number, not 'many'"),
        ("QLAP_MAX_RUNS", "0", "QLAP_MAX_RUNS must be at least 1, not 0"),
        ("QLAP_LOG_EVERY", "-3", "QLAP_LOG_EVERY must be at least 1, not -3"),
    ],
)
def test_bad_values_name_the_variable(name, value, message):
    with pytest.raises(SettingsError) as error:
        Settings.from_env({name: value})
    assert str(error.value) == message


def test_every_variable_is_documented_in_the_module_and_the_design():
    import app.settings as module

    design = (Path(__file__).resolve().parents[2] / "docs" / "design.md").read_text()
    for name in (
        "QLAP_DB",
        "QLAP_DATA",
        "QLAP_MAX_RUNS",
        "QLAP_LOG_EVERY",
        "QLAP_STOP_TIMEOUT",
    ):
        assert f"``{name}``" in module.__doc__
        assert f"`{name}`" in design, f"{name} missing from docs/design.md"


@pytest.mark.parametrize("command", [["report", "1"], ["experiment", "--agents", "1"]])
def test_a_bad_environment_variable_is_a_one_line_command_error(command, monkeypatch, capsys):
    from app.cli import main

    monkeypatch.setenv("QLAP_MAX_RUNS", "abc")
    assert main(command) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith("error: QLAP_MAX_RUNS must be a whole number, not 'abc'")
    )
