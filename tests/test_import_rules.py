"""The layout's rules: ``qlap/`` imports only numpy, scipy and the standard library; ``sim/``
never imports ``qlap`` or ``app`` (docs/design.md, *The layout*)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(folder: str) -> dict[str, set[str]]:
    """Top-level module names imported by each file of ``folder``."""
    found = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        found[str(path.relative_to(ROOT))] = names
    return found


def test_qlap_imports_only_numpy_scipy_and_the_standard_library() -> None:
    allowed = set(sys.stdlib_module_names) | {"numpy", "scipy", "qlap", "__future__"}
    offending = {
        path: sorted(names - allowed) for path, names in _imports("qlap").items() if names - allowed
    }
    assert offending == {}


def test_sim_knows_nothing_of_qlap_or_the_app() -> None:
    offending = {
        path: sorted(names & {"qlap", "app"})
        for path, names in _imports("sim").items()
        if names & {"qlap", "app"}
    }
    assert offending == {}
    assert len(_imports("sim")) >= 5 and len(_imports("qlap")) >= 10
