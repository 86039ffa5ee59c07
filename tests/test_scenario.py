"""Scenario files: every shipped one loads valid; malformed ones are rejected by name."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from gcm_env.connectivity import GCMModel
from gcm_env.scenario import (
    Box,
    GCMParams,
    ScenarioError,
    list_scenarios,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)


def test_required_scenarios_are_shipped():
    assert {"academic", "forest", "open"} <= set(list_scenarios())


def test_shipped_scenario_has_valid_start_and_goal(shipped_scenario):
    s = shipped_scenario
    model = GCMModel.from_scenario(s)
    assert model.explain_invalid(s.start) is None
    assert model.explain_invalid(s.goal) is None
    assert s.start.shape == s.goal.shape == (s.n_robots, 4)


def test_academic_and_forest_match_the_paper():
    a = load_scenario("academic")
    np.testing.assert_allclose(a.bounds.hi - a.bounds.lo, [12, 5, 2])
    assert a.n_robots == 4 and len(a.obstacles) > 0
    f = load_scenario("forest")
    np.testing.assert_allclose(f.bounds.hi - f.bounds.lo, [20, 20, 5])
    assert load_scenario("open").obstacles == ()


def base() -> dict:
    return {
        "name": "t",
        "bounds": {"min": [0, 0, 0], "max": [12, 5, 2]},
        "obstacles": [{"type": "box", "center": [6, 2.5, 1], "size": [1, 1, 2], "yaw": 30}],
        "fleet": {
            "start": [[1, 1, 1, 0], [1, 3, 1, 0], [2.5, 2, 1, 0], [2.5, 4, 1, 0]],
            "goal": [[10, 1, 1, 0], [10, 3, 1, 0], [11.5, 2, 1, 0], [11.5, 4, 1, 90]],
        },
        "gcm": {"D": 2.5},
    }


def test_base_loads_with_degrees_converted():
    s = scenario_from_dict(base())
    assert isinstance(s.obstacles[0], Box)
    assert math.isclose(s.obstacles[0].yaw, math.radians(30))
    assert math.isclose(s.goal[3, 3], math.pi / 2)
    assert s.gcm == GCMParams()


def _set(d: dict, path: str, value) -> dict:
    keys = path.split(".")
    node = d
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return d


_DELETE = object()

MALFORMED = [
    ("unknown top key", "colour", "red", r"colour: unknown key"),
    ("unknown obstacle key", "obstacles.0.mass", 3, r"obstacles\[0\]\.mass: unknown key"),
    ("unknown gcm key", "gcm.range", 3, r"gcm\.range: unknown key"),
    ("missing bounds", "bounds", _DELETE, r"bounds: missing required key"),
    ("missing name", "name", _DELETE, r"name: missing required key"),
    ("wrong type", "bounds.min", "zero", r"bounds\.min: expected a list of 3 numbers"),
    ("wrong type in gcm", "gcm.D", "far", r"gcm\.D: expected a number"),
    ("bool is not a number", "obstacles.0.yaw", True, r"obstacles\[0\]\.yaw: expected a number"),
    ("NaN", "fleet.start.0", [float("nan"), 1, 1, 0], r"fleet\.start\[0\]\[0\]: expected a finite"),
    ("inf in gcm", "gcm.D", float("inf"), r"gcm\.D: expected a finite"),
    ("empty bounds", "bounds.max", [0, 5, 2], r"min x \(0.0\) must be below max x"),
    ("bad obstacle type", "obstacles.0.type", "cone", r"obstacles\[0\]\.type: expected one of"),
    (
        "negative size",
        "obstacles.0.size",
        [1, -1, 2],
        r"obstacles\[0\]\.size\[1\]: expected a positive",
    ),
    ("short robot row", "fleet.goal.1", [1, 2, 3], r"fleet\.goal\[1\]: expected a list of 4"),
    (
        "robot count mismatch",
        "fleet.goal",
        [[10, 1, 1, 0], [10, 3, 1, 0]],
        r"start has 4 robots but goal has 2",
    ),
    (
        "start inside an obstacle",
        "fleet.start.0",
        [6, 2.5, 1, 0],
        r"fleet\.start.*robot 0.*obstacle 0",
    ),
    ("robots in each other's cylinder", "fleet.start.1", [1.2, 1.1, 1.3, 0], r"robots 0 and 1"),
    ("start outside bounds", "fleet.start.0", [-1, 1, 1, 0], r"robot 0 .* outside the bounds"),
    ("disconnected goal", "fleet.goal.0", [6, 0.3, 1, 0], r"fleet\.goal.*lambda2 .* below"),
    ("inconsistent gcm", "gcm.d_1", 3.0, r"gcm\.d_1: 3\.0 must be smaller than gcm\.D \(2\.5\)"),
]


@pytest.mark.parametrize(
    ("what", "path", "value", "message"), MALFORMED, ids=[m[0] for m in MALFORMED]
)
def test_malformed_file_is_rejected_naming_the_problem(tmp_path, what, path, value, message):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(_set(base(), path, value)))
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(f)
    assert str(f) in str(info.value)


def test_not_yaml_and_not_a_mapping(tmp_path):
    f = tmp_path / "x.yaml"
    f.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(f)
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(f)


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="academic"):
        load_scenario("no-such-scenario")


def test_round_trip(tmp_path, shipped_scenario):
    path = tmp_path / "s.yaml"
    save_scenario(shipped_scenario, path)
    again = load_scenario(path)
    assert scenario_to_dict(again) == scenario_to_dict(shipped_scenario)
    np.testing.assert_allclose(again.start, shipped_scenario.start)
    assert not list(tmp_path.glob(".*.tmp"))


def test_scenario_imports_no_part_of_the_model():
    # the start/goal check lives next to the model (gcm_env.connectivity.check_scenario)
    import ast
    from pathlib import Path

    import gcm_env.scenario as mod

    tree = ast.parse(Path(mod.__file__).read_text())
    imported = {
        n.module if isinstance(n, ast.ImportFrom) else a.name
        for n in ast.walk(tree)
        if isinstance(n, (ast.Import, ast.ImportFrom))
        for a in n.names
    }
    assert not {m for m in imported if m and m.split(".")[-1] in ("connectivity", "geometry")}


def test_check_true_still_refuses_an_invalid_start():
    from gcm_env.connectivity import check_scenario

    d = scenario_to_dict(load_scenario("academic"))
    d["fleet"]["start"][1] = list(d["fleet"]["start"][0])  # two robots at one point
    with pytest.raises(ScenarioError, match=r"fleet\.start is not a valid configuration"):
        scenario_from_dict(d, source="x.yaml")
    with pytest.raises(ScenarioError, match="alpha cylinder"):
        check_scenario(scenario_from_dict(d, source="x.yaml", check=False))
