"""Every class of ``qlap/`` declares its state in one place (docs/design.md, *How the agent is
composed*): each attribute a method reads or writes on ``self`` is a method, a class-level
field or annotation, or assigned in ``__init__``.  A class that read another class's fields
through ``self`` (a mixin) would fail here; what a part needs of another it reaches through
the reference its constructor was given."""

from __future__ import annotations

import ast
from pathlib import Path

QLAP = Path(__file__).resolve().parents[1] / "qlap"


def _declared(cls: ast.ClassDef) -> set[str]:
    names: set[str] = set()
    for node in cls.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            names.add(node.name)
            if node.name == "__init__":
                names |= _assigned(node)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
    return names


def _assigned(function: ast.AST) -> set[str]:
    found = set()
    for node in ast.walk(function):
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign | ast.AugAssign):
            targets = [node.target]
        for target in targets:
            for item in ast.walk(target):
                if _on_self(item):
                    found.add(item.attr)  # type: ignore[attr-defined]
    return found


def _on_self(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id in ("self", "cls")
    )


def _undeclared() -> list[str]:
    found = []
    for path in sorted(QLAP.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
            inherited = {"args"} if cls.bases else set()  # an exception's own
            declared = _declared(cls) | inherited
            for node in ast.walk(cls):
                name = getattr(node, "attr", "")
                if _on_self(node) and name not in declared and not name.startswith("__"):
                    found.append(f"{path.name}:{node.lineno} {cls.name}.{node.attr}")  # type: ignore[attr-defined]
    return found


def test_every_attribute_a_qlap_class_uses_is_declared_in_it():
    assert _undeclared() == []


def test_the_agent_s_parts_are_no_mixins():
    bases = {}
    for path in sorted(QLAP.glob("*.py")):
        for cls in (n for n in ast.parse(path.read_text()).body if isinstance(n, ast.ClassDef)):
            bases[cls.name] = [ast.unparse(b) for b in cls.bases]
    parts = ("Agent", "Model", "Planning", "CallStack", "Exploration", "Discovery")
    assert {name: bases[name] for name in (*parts, "LandmarkLearning", "BufferedContexts")} == {
        name: [] for name in (*parts, "LandmarkLearning", "BufferedContexts")
    }
