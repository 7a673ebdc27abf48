"""The README names every CLI command and every API route, as sqlite-utils checks its docs."""

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _normalised(path: str) -> str:
    """``/api/runs/{run_id}/stop`` and ``/api/runs/{id}/stop`` name the same route."""
    return re.sub(r"\{[^}]*\}", "{}", path)


def test_every_cli_command_is_in_the_readme():
    from app.cli import COMMANDS

    missing = [name for name in COMMANDS if f"qlap {name}" not in README]
    assert missing == []


def test_every_api_route_is_in_the_readme(tmp_path):
    pytest.importorskip("fastapi")
    from app.main import create_app
    from app.settings import Settings

    schema = create_app(Settings(db_path=tmp_path / "qlap.db")).openapi()
    documented = _normalised(README)
    missing = [
        f"{method.upper()} {path}"
        for path, operations in schema["paths"].items()
        for method in operations
        if f"{method.upper()} {_normalised(path)}" not in documented
    ]
    assert missing == []


def test_the_readme_stays_short():
    assert len(README.encode("utf-8")) <= 25_000
    assert len(README.splitlines()) <= 250
