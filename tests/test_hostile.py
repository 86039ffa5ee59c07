"""Hostile input files (tests/hostile/): every one is refused fast, on one line, naming the file
and the key; no command hangs, and `gcm` exits 2 without a traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcm_env.safe_load import MAX_DEPTH, parse_json, parse_yaml, read_bounded
from gcm_env.scenario import GCMParams, ScenarioError, load_scenario, scenario_from_dict

HOSTILE = Path(__file__).resolve().parent / "hostile"
REPO = HOSTILE.parent.parent


def gcm(capsys, *argv: str) -> tuple[int, str, str]:
    from baselines.cli import main

    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------------------- scenario files


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("laughs.yaml", "more than 2000000 values once aliases are expanded"),
        ("huge_int.yaml", "gcm.c_max: expected a finite number"),
        ("huge_bounds.yaml", "bounds.min[0]: must be within +-1e+06"),
        ("negative_dxy_min.yaml", "gcm.dxy_min: must be positive, got -1"),
        ("negative_d_m.yaml", "gcm.d_m: must be positive, got -0.25"),
        ("duplicate_key.yaml", "line 2, column 1: duplicate key 'name'"),
        ("sexagesimal.yaml", "gcm.c_max: expected a number, got '1:30'"),
        ("syntax_error.yaml", "not valid YAML: line"),
        ("not_utf8.yaml", "not UTF-8 text (invalid byte at offset 9)"),
        ("deep.yaml", f"nested deeper than {MAX_DEPTH} levels"),
    ],
)
def test_hostile_scenario_is_refused_on_one_line(capsys, name, expected):
    path = HOSTILE / name
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and expected in msg and "\n" not in msg, msg
    code, _, err = gcm(capsys, "inspect", str(path))
    assert code == 2
    line = one_line_error(err)
    assert expected in line and str(path) in line


def test_yaml_1_2_numbers():
    s = load_scenario(HOSTILE / "yaml12_exponent.yaml")
    assert s.gcm.lambda2_min == 0.5
    data = parse_yaml("a: 017\nb: yes\nc: 0x10\nd: 0o10\ne: 2024-01-01\nf: .5\ng: +1.5e+2", "f")
    assert data == {"a": 17, "b": "yes", "c": 16, "d": 8, "e": "2024-01-01", "f": 0.5, "g": 150}


def test_recursive_alias_and_merge_keys():
    with pytest.raises(ValueError, match="recursive alias"):
        parse_yaml("a: &a [1, *a]", "r.yaml")
    assert parse_yaml("base: &b {x: 1}\nc: {<<: *b, y: 2}", "m.yaml")["c"] == {"x": 1, "y": 2}


def test_integers_beyond_the_float_range_from_a_dict():
    d = load_scenario("academic", check=False)
    from gcm_env.scenario import scenario_to_dict

    raw = scenario_to_dict(d)
    raw["bounds"]["max"][0] = 10**400
    with pytest.raises(ScenarioError, match=r"bounds\.max\[0\]: expected a finite number"):
        scenario_from_dict(raw, source="x.yaml")


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("k_alpha_e", 0.0, "gcm.k_alpha_e: must be positive"),
        ("sigma", -2.0, "gcm.sigma: must be positive"),
        ("lambda2_min", 0.0, "gcm.lambda2_min: must be positive"),
        ("d_o_min", -0.1, "gcm.d_o_min: must be >= 0"),
        ("dz_min", 1.5, "gcm.dz_min: 1.5 must be smaller than gcm.dz_max (1.0)"),
        ("d_M", 0.1, "gcm.d_m: 0.25 must be smaller than gcm.d_M (0.1)"),
        ("c_max", 1e7, "gcm.c_max: must be within"),
    ],
)
def test_gcm_overrides_are_checked_against_their_meaning(key, value, expected):
    with pytest.raises(ScenarioError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        GCMParams(**{key: value})
    assert GCMParams(d_o_min=0.0).d_o_min == 0.0  # line of sight lost only at contact


def test_devices_and_big_files_are_not_read(tmp_path):
    with pytest.raises(ValueError, match="/dev/zero: not a regular file"):
        read_bounded("/dev/zero")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * 2048)
    with pytest.raises(ValueError, match="larger than 1024 bytes"):
        read_bounded(big, limit=1024)
    with pytest.raises(ScenarioError, match="/dev/zero: not a regular file"):
        load_scenario("/dev/zero")


def test_gym_make_refuses_a_hostile_file_with_a_scenario_error():
    import gymnasium as gym

    import gcm_env  # noqa: F401 - registers the environments

    with pytest.raises(ScenarioError, match="gcm.c_max: expected a finite number"):
        gym.make("gcm_env/GCM-v1", scenario=str(HOSTILE / "huge_int.yaml"))


def test_errors_are_one_line_in_the_c_locale(tmp_path):
    bad = tmp_path / "ünïcode.yaml"
    bad.write_text((HOSTILE / "negative_d_m.yaml").read_text().replace("negative-d-m", "nämé"))
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONIOENCODING": ""}
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.cli", "inspect", str(bad)],
        capture_output=True,
        env=env,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 2
    err = proc.stderr.decode("utf-8", "replace")
    assert "gcm.d_m: must be positive" in one_line_error(err)


# ----------------------------------------------------------------------------- plan files


def small_plan(n_robots: int = 4, scenario_path: str | None = None) -> dict:
    s = load_scenario("academic", check=False)
    t = np.linspace(0, 1, 5)[:, None, None]
    q = (1 - t) * s.start[None] + t * s.goal[None]
    return {
        "scenario": "academic",
        "scenario_path": scenario_path if scenario_path is not None else str(s.source),
        "waypoints": q[:, :n_robots].tolist(),
    }


def write_plan(tmp_path: Path, doc, name: str = "plan.json") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("doc", "expected"),
    [
        ("null", "a plan must be a JSON object, got NoneType"),
        ("5", "a plan must be a JSON object, got int"),
        ("[" * 100_000 + "]" * 100_000, f"nested deeper than {MAX_DEPTH} levels"),
        ('{"waypoints": NaN}', "NaN is not a JSON number"),
        ("{}", "key 'waypoints' is missing"),
        ('{"waypoints": [[1, 2], [3]]}', "'waypoints' must be a rectangular array of numbers"),
        ('{"waypoints": [[[0, 0, 0, 0]]]}', "'waypoints' must have shape (M >= 2"),
        ('{"waypoints": [["a", 1]]}', "rectangular array of numbers"),
        ('{"waypoints": [[[1e300, 0, 0, 0], [0, 0, 0, 0]]] }', "beyond"),
        ('{"waypoints": 1, "scenario": 5}', "'scenario' must be a string"),
        ("{'waypoints': 1}", "not valid JSON: line 1, column 2"),
    ],
)
def test_hand_edited_plan_is_refused_on_one_line(capsys, tmp_path, doc, expected):
    plan = write_plan(tmp_path, doc)
    code, _, err = gcm(capsys, "plot", str(plan), "--out", str(tmp_path / "fig"))
    assert code == 2
    line = one_line_error(err)
    assert expected in line and str(plan) in line, line
    assert not (tmp_path / "fig").exists() or not any((tmp_path / "fig").iterdir())


def test_plan_with_fewer_raw_robots_is_refused(capsys, tmp_path):
    doc = small_plan()
    doc["raw_waypoints"] = small_plan(3)["waypoints"]
    code, _, err = gcm(capsys, "plot", str(write_plan(tmp_path, doc)), "--out", str(tmp_path))
    assert code == 2
    assert "'raw_waypoints' has 3 robots, 'waypoints' 4" in one_line_error(err)


def test_plan_per_waypoint_values_must_match(capsys, tmp_path):
    doc = small_plan()
    doc["cost"] = [1.0, 2.0]
    code, _, err = gcm(capsys, "plot", str(write_plan(tmp_path, doc)), "--out", str(tmp_path))
    assert code == 2 and "'cost' has 2 values for 5 waypoints" in one_line_error(err)


@pytest.mark.parametrize("target", ["laughs.yaml", "/dev/zero"])
def test_plan_pointing_at_a_hostile_scenario_draws_without_it(capsys, tmp_path, target):
    ref = target if target.startswith("/") else str(HOSTILE / target)
    doc = small_plan(scenario_path=ref)
    doc["scenario"] = ref
    code, out, err = gcm(capsys, "plot", str(write_plan(tmp_path, doc)), "--out", str(tmp_path))
    assert code == 0, err
    assert "paths.png" in out and "adjacency.png" not in out  # no scenario: no A_ij


def test_plot_into_a_file_is_refused(capsys, tmp_path):
    plan = write_plan(tmp_path, small_plan())
    code, _, err = gcm(capsys, "plot", str(plan), "--out", str(plan))
    assert code == 2 and "is not a folder" in one_line_error(err)


# ----------------------------------------------------------------------------- options


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["show", "academic", "--dpi", "100000", "--out", "x.png"], "argument --dpi"),
        (["show", "academic", "--elev", "nan", "--out", "x.png"], "argument --elev"),
        (["plan", "academic", "--dt", "1e-300", "--out", "p.json"], "argument --dt"),
        (["plan", "academic", "--resolution", "0", "--out", "p.json"], "argument --resolution"),
        (["plan", "academic", "--time-limit", "inf", "--out", "p.json"], "--time-limit"),
        (["plan", "academic", "--seed", "-3", "--out", "p.json"], "argument --seed"),
        (["plan", "academic", "--neb-iters", "1e9", "--out", "p.json"], "--neb-iters"),
        (["generate", "forest", "--seed", "0", "--density", "100", "--out", "f.yaml"], "[0, 1]"),
    ],
)
def test_out_of_range_options_are_refused_before_any_work(
    capsys, tmp_path, monkeypatch, argv, expected
):
    monkeypatch.chdir(tmp_path)
    code, _, err = gcm(capsys, *argv)
    assert code == 2
    assert expected in one_line_error(err)
    assert list(tmp_path.iterdir()) == []


def test_parse_json_refuses_deep_nesting_in_linear_time():
    with pytest.raises(ValueError, match="nested deeper"):
        parse_json('{"a": ' * 50_000 + "1" + "}" * 50_000, "d.json")
    assert parse_json('{"a": "[[[[{{{{"}', "s.json") == {"a": "[[[[{{{{"}


@pytest.mark.parametrize(
    ("name", "kind"), [("plan_null.json", "NoneType"), ("plan_five.json", "int")]
)
def test_hostile_plan_files(capsys, tmp_path, name, kind):
    code, _, err = gcm(capsys, "plot", str(HOSTILE / name), "--out", str(tmp_path))
    assert code == 2
    assert f"a plan must be a JSON object, got {kind}" in one_line_error(err)
