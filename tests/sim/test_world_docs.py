"""docs/design.md's variable table documents every world variable with its kind and range."""

from __future__ import annotations

import re
from pathlib import Path

from sim.variables import VARIABLES

README = Path(__file__).resolve().parents[2] / "docs" / "design.md"


def _documented() -> dict[str, tuple[str, str]]:
    text = README.read_text(encoding="utf-8")
    section = text.split("<!-- section:world -->")[1].split("<!-- /section:world -->")[0]
    rows: dict[str, tuple[str, str]] = {}
    for line in section.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].startswith("`"):
            names = re.findall(r"`(\w+)`", cells[0])
            ranges = re.findall(r"\[[^\]]*\]|\{[^}]*\}", cells[2])
            if len(ranges) == 1:
                ranges *= len(names)
            for name, interval in zip(names, ranges, strict=True):
                rows[name] = (cells[1], interval)
    return rows


def _format(low: float, high: float) -> str:
    def number(value: float) -> str:
        return f"{value:g}".replace("-", "−")

    return f"[{number(round(low, 1))}, {number(round(high, 1))}]"


def test_every_variable_is_documented_with_its_kind_and_range() -> None:
    documented = _documented()
    assert list(documented) == [v.name for v in VARIABLES]
    for variable in VARIABLES:
        kind, interval = documented[variable.name]
        assert kind == variable.kind, variable.name
        expected = "{0, 1}" if variable.kind == "nominal" else _format(variable.low, variable.high)
        assert interval == expected, variable.name
