"""The harness's planner interface (baselines/bench/interface.py) sits under both implementations.

``planner.py`` (this project's planners, the name lookup) and ``ompl_peer.py`` (OMPL in its own
interpreter) import the interface, never each other; the peer is loaded by name.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import baselines.bench.interface as interface
import baselines.bench.planner as planner

BENCH = Path(__file__).resolve().parent.parent / "baselines" / "bench"


def _imported(path: Path) -> set[str]:
    """Every module ``path`` imports, at module level or in functions."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize(
    ("module", "other"),
    [("planner.py", "baselines.bench.ompl_peer"), ("ompl_peer.py", "baselines.bench.planner")],
)
def test_planner_and_peer_import_the_interface_not_each_other(module, other):
    mods = _imported(BENCH / module)
    assert "baselines.bench.interface" in mods
    assert other not in mods


def test_the_interface_imports_nothing_of_the_harness():
    assert not {m for m in _imported(BENCH / "interface.py") if m.startswith("baselines")}


def test_the_old_names_are_the_interface():
    assert planner.PlannerOutput is interface.PlannerOutput
    assert planner.BenchPlanner is interface.BenchPlanner


def test_the_peer_is_loaded_by_its_name(tmp_path):
    """Without an OMPL interpreter the peer's own constructor refuses: it was found by name."""
    missing = str(tmp_path / "no-python")
    with pytest.raises(RuntimeError, match="no OMPL interpreter"):
        planner.make_bench_planner(planner.parse_spec("ompl-trrt"), ompl_python=missing)
