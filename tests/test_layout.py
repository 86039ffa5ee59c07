"""The rooms of ``baselines`` import downwards only (docs/architecture.md, "Layout")."""

from __future__ import annotations

import ast
import importlib
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: lowest first: a room may import only the rooms before it (and gcm_env).
ROOMS = ["planning", "policies", "data", "bench", "cli"]


def _room(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "baselines" or len(parts) < 2:
        return None
    return parts[1] if parts[1] in ROOMS else None


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module ``path`` imports (at any depth, in functions too), with its line."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return out


def test_no_room_imports_a_higher_room_and_gcm_env_imports_no_baselines():
    bad = []
    for room in ROOMS:
        rank = ROOMS.index(room)
        for path in sorted((ROOT / "baselines" / room).rglob("*.py")):
            for line, mod in _imports(path):
                other = _room(mod)
                if other is not None and ROOMS.index(other) > rank:
                    bad.append(f"{path.relative_to(ROOT)}:{line} ({room}) imports {mod}")
    for path in sorted((ROOT / "gcm_env").rglob("*.py")):
        for line, mod in _imports(path):
            if mod.split(".")[0] in ("baselines", "train", "benchmarks"):
                bad.append(f"{path.relative_to(ROOT)}:{line} (gcm_env) imports {mod}")
    assert not bad, "imports against the layout:\n" + "\n".join(bad)


def test_the_rule_catches_an_upward_import(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("def f():\n    from baselines.cli.demos import main\n")
    assert [_room(m) for _, m in _imports(p)] == ["cli", "cli"]


def test_every_baselines_module_lives_in_a_room():
    loose = [
        p.name
        for p in (ROOT / "baselines").glob("*.py")
        if p.name not in ("__init__.py", "_moved.py")
    ]
    assert not loose, f"modules outside the rooms: {loose}"


@pytest.mark.parametrize("old", ["baselines.trrt", "baselines.expert", "baselines.demos_cli"])
def test_the_flat_names_still_import_the_same_module_with_a_warning(old):
    from baselines._moved import MOVED

    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert mod is importlib.import_module(MOVED[old])
    assert any(
        issubclass(w.category, DeprecationWarning) and MOVED[old] in str(w.message) for w in caught
    )
