"""Scenario files: every shipped one loads valid; malformed ones are rejected by name."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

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


def _fresh_python(code: str) -> subprocess.CompletedProcess:
    root = Path(__file__).resolve().parent.parent
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(root)),
    )


def test_scenario_imports_no_part_of_the_model():
    # the start/goal check is the model's (gcm_env.connectivity.check_scenario), imported by
    # the checked path on use: parsing alone loads neither the model nor numba
    r = _fresh_python(
        "import sys\n"
        "from gcm_env.scenario import load_scenario\n"
        "s = load_scenario('academic', check=False)\n"
        "print(','.join(m for m in ('gcm_env.connectivity', 'gcm_env.geometry', 'numba')"
        " if m in sys.modules))"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_checked_load_needs_no_other_import_first(tmp_path):
    # no hook to install: load_scenario alone (nothing else imported) runs the model's check
    d = scenario_to_dict(load_scenario("academic", check=False))
    d["fleet"]["start"][0] = [6.0, 2.5, 1.0, 0.0]  # inside the first wall
    path = tmp_path / "inside.yaml"
    path.write_text(yaml.safe_dump(d))
    r = _fresh_python(
        "from gcm_env.scenario import ScenarioError, load_scenario\n"
        "try:\n"
        f"    load_scenario({str(path)!r})\n"
        "except ScenarioError as e:\n"
        "    print(e)\n"
    )
    assert r.returncode == 0, r.stderr
    assert "fleet.start is not a valid configuration: robot 0" in r.stdout
    assert "from obstacle" in r.stdout and "within d_m = 0.25" in r.stdout


def test_check_true_still_refuses_an_invalid_start():
    from gcm_env.connectivity import check_scenario

    d = scenario_to_dict(load_scenario("academic"))
    d["fleet"]["start"][1] = list(d["fleet"]["start"][0])  # two robots at one point
    with pytest.raises(ScenarioError, match=r"fleet\.start is not a valid configuration"):
        scenario_from_dict(d, source="x.yaml")
    with pytest.raises(ScenarioError, match="alpha cylinder"):
        check_scenario(scenario_from_dict(d, source="x.yaml", check=False))
