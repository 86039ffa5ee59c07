"""The `gcm` command line: scenarios, inspect, show, generate, and the malformed-file battery."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcm_env.cli import build_parser, main, parse_positions
from gcm_env.scenario import list_scenarios, load_scenario

REPO = Path(__file__).resolve().parent.parent

# A regular tetrahedron of side 2 (docs/gcm-model.md sanity values: lambda2 = 4, cost = 2.237).
TETRA = "2,2,1;4,2,1;3,3.7320508,1;3,2.5773503,2.6329932"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# ----------------------------------------------------------------------------- scenarios


def test_scenarios_lists_shipped(capsys):
    code, out, _ = run(capsys, "scenarios")
    assert code == 0
    for name in ("academic", "forest", "open"):
        assert name in list_scenarios()
        assert any(line.startswith(name) for line in out.splitlines())


def test_scenarios_verbose_prints_descriptions(capsys):
    code, out, _ = run(capsys, "scenarios", "-v")
    assert code == 0
    assert "quadrotors" in out


# ----------------------------------------------------------------------------- inspect


def test_inspect_text_default_start(capsys):
    code, out, err = run(capsys, "inspect", "academic")
    assert code == 0, err
    assert "lambda2: 2" in out
    assert "cost: 16.529" in out
    assert "adjacency A (N x N):" in out
    for w in ("gamma_a", "gamma_b", "beta", "alpha_r", "alpha_e"):
        assert w in out


def test_inspect_json_keys_and_values(capsys):
    code, out, _ = run(capsys, "inspect", "academic", "--json")
    assert code == 0
    r = json.loads(out)
    for key in ("lambda2", "cost", "adjacency", "valid", "weights", "alpha", "positions"):
        assert key in r
    a = np.array(r["adjacency"])
    assert a.shape == (4, 4)
    np.testing.assert_allclose(a, a.T)
    assert r["valid"] is True
    assert r["lambda2"] == pytest.approx(2.0)
    assert np.array(r["weights"]["alpha_e"]).shape == (4, 8)


def test_inspect_positions_tetrahedron_sanity(capsys):
    code, out, _ = run(capsys, "inspect", "open", "--positions", TETRA, "--json")
    assert code == 0
    r = json.loads(out)
    assert r["lambda2"] == pytest.approx(4.0, abs=1e-6)
    assert r["cost"] == pytest.approx(100 * np.exp(0.2 - 4), abs=1e-4)
    np.testing.assert_allclose(np.array(r["adjacency"]), 1 - np.eye(4), atol=1e-6)


def test_inspect_positions_invalid_config_reports_reason(capsys):
    # robot 0 inside wall A of academic: valid is false, lambda2 is 0, exit code still 0
    pos = "4.0,0.5,1;4,2.5,1;2.5,1.5,1;2.5,3.5,1"
    code, out, _ = run(capsys, "inspect", "academic", "--positions", pos, "--json")
    assert code == 0
    r = json.loads(out)
    assert r["valid"] is False and r["lambda2"] == 0.0 and r["cost"] == 100.0
    assert "robot 0" in r["reason"] and "obstacle 0" in r["reason"]


def test_inspect_goal_config(capsys):
    code, out, _ = run(capsys, "inspect", "forest", "--config", "goal", "--json")
    assert code == 0
    r = json.loads(out)
    assert r["configuration"] == "goal"
    np.testing.assert_allclose(np.array(r["positions"])[:, :3], load_scenario("forest").goal[:, :3])


def test_parse_positions_yaw_in_degrees():
    q = parse_positions("1,2,3,90; 4,5,6")
    np.testing.assert_allclose(q, [[1, 2, 3, np.pi / 2], [4, 5, 6, 0]])


@pytest.mark.parametrize(
    ("positions", "expected"),
    [
        ("1,2;3,4,5", "robot 0"),
        ("1,2,3;nan,4,5", "robot 1 x = 'nan' is not finite"),
        ("1,2,3;4,inf,5", "not finite"),
        ("1,2,3;a,b,c", "not a number"),
        ("1,2,3", "at least 2 robots"),
        ("", "empty"),
        ("1,2,3;;4,5,6", "robot 1"),
        ("1,2,3,4,5;1,2,3", "5 numbers"),
    ],
)
def test_inspect_bad_positions_exit_2(capsys, positions, expected):
    code, out, err = run(capsys, "inspect", "academic", "--positions", positions)
    assert code == 2
    assert expected in err
    assert "Traceback" not in err
    assert out == ""


def test_unknown_scenario_exit_2(capsys):
    code, _, err = run(capsys, "inspect", "no_such_scenario")
    assert code == 2
    assert "no_such_scenario" in err and "academic" in err


def test_missing_file_exit_2(capsys, tmp_path):
    code, _, err = run(capsys, "inspect", str(tmp_path / "missing.yaml"))
    assert code == 2
    assert "missing.yaml" in err and "Traceback" not in err


def test_no_subcommand_and_argparse_errors_exit_2(capsys):
    assert main([]) == 2
    assert main(["inspect"]) == 2  # missing SCENARIO
    assert main(["frobnicate"]) == 2
    capsys.readouterr()
    assert main(["--help"]) == 0


# ----------------------------------------------------------------------------- show


def test_show_writes_png_atomically(capsys, tmp_path):
    out = tmp_path / "sub" / "academic.png"
    code, stdout, err = run(capsys, "show", "academic", "--out", str(out))
    assert code == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 20_000
    assert "lambda2 = 2.0000" in stdout
    assert [p.name for p in out.parent.iterdir()] == ["academic.png"]  # no temp files left


def test_show_positions_and_bad_input_writes_nothing(capsys, tmp_path):
    out = tmp_path / "f.png"
    code, _, err = run(
        capsys, "show", "forest", "--positions", "9,6,1.5;10,7.5,1.2;11,6,1.6", "--out", str(out)
    )
    assert code == 0, err
    assert out.exists()
    bad = tmp_path / "bad.png"
    code, _, err = run(capsys, "show", "forest", "--positions", "9,6;1,1,1", "--out", str(bad))
    assert code == 2 and "robot 0" in err
    assert not bad.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


# ----------------------------------------------------------------------------- generate


def test_generate_forest_writes_valid_deterministic_file(capsys, tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    assert main(["generate", "forest", "--seed", "3", "--out", str(a)]) == 0
    assert main(["generate", "forest", "--seed", "3", "--out", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    s = load_scenario(a)  # checks start and goal
    assert s.name == "forest-s3" and s.n_robots == 4
    np.testing.assert_allclose(s.bounds.hi, [20, 20, 5])
    capsys.readouterr()
    code, out, _ = run(capsys, "inspect", str(a), "--json")
    assert code == 0 and json.loads(out)["valid"] is True


def test_generate_options(capsys, tmp_path):
    f = tmp_path / "g.yaml"
    args = [
        "generate",
        "forest",
        "--seed",
        "1",
        "--size",
        "12,8,3",
        "--density",
        "0.1",
        "--robots",
        "6",
        "--name",
        "small",
        "--out",
        str(f),
    ]
    assert main(args) == 0
    s = load_scenario(f)
    assert s.name == "small" and s.n_robots == 6
    np.testing.assert_allclose(s.bounds.hi, [12, 8, 3])


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--size", "20,20"], "--size"),
        (["--size", "20,-1,5"], "(0, 1000]"),
        (["--size", "20,1e9,5"], "(0, 1000]"),
        (["--density", "nan"], "density"),
        (["--density", "100"], "argument --density: expected a number in [0, 1]"),
        (["--density", "1", "--size", "100,100,5"], "at most 5000"),
        (["--robots", "1"], "--robots"),
        (["--name", ""], "argument --name: expected a non-empty string"),
        (["--name", "a\nb"], "control characters"),
        (["--seed", "99999999999999999999999"], "--seed"),
        (["--robots", "40", "--size", "6,6,2"], "do not fit"),
        (["--seed", "-1"], "--seed"),
    ],
)
def test_generate_bad_options_exit_2(capsys, tmp_path, extra, expected):
    out = tmp_path / "x.yaml"
    argv = ["generate", "forest", "--seed", "0", "--out", str(out), *extra]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert expected in err and "Traceback" not in err
    assert not out.exists()


# ----------------------------------------------------------------------------- extension


def test_parser_can_be_extended():
    parser = build_parser()
    p = parser.subcommands.add_parser("hello")
    p.add_argument("--code", type=int, default=0)
    p.set_defaults(func=lambda args: args.code)
    assert main(["hello", "--code", "7"], parser=parser) == 7
    assert main(["inspect", "open", "--json"], parser=parser) == 0


# ----------------------------------------------------------------------------- malformed files

BASE = {
    "name": "tiny",
    "bounds": {"min": [0, 0, 0], "max": [10, 6, 3]},
    "obstacles": [{"type": "box", "center": [5, 3, 1.5], "size": [1, 1, 3]}],
    "fleet": {
        "start": [[1, 1, 1, 0], [1, 3, 1, 0], [3, 1, 1, 0], [3, 3, 1, 0]],
        "goal": [[7, 1, 1, 0], [7, 3, 1, 0], [9, 1, 1, 0], [9, 3, 1, 0]],
    },
}


def _variant(path: list, value) -> dict:
    d = json.loads(json.dumps(BASE))
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


_DELETE = object()

MALFORMED = {
    # case: (yaml text, substrings the message must contain)
    "unknown top-level key": (
        yaml.safe_dump(_variant(["colour"], "red")),
        ["colour", "unknown key"],
    ),
    "unknown obstacle key": (
        yaml.safe_dump(_variant(["obstacles", 0, "radius"], 1.0)),
        ["obstacles[0].radius"],
    ),
    "unknown gcm key": (yaml.safe_dump(_variant(["gcm"], {"Dmax": 3})), ["gcm.Dmax"]),
    "wrong type bounds": (yaml.safe_dump(_variant(["bounds", "min"], "zero")), ["bounds.min"]),
    "wrong type radius": (
        yaml.safe_dump(
            _variant(["obstacles", 0], {"type": "sphere", "center": [5, 3, 1], "radius": "big"})
        ),
        ["obstacles[0].radius"],
    ),
    "unknown obstacle type": (
        yaml.safe_dump(_variant(["obstacles", 0, "type"], "cone")),
        ["obstacles[0].type", "cone"],
    ),
    "missing bounds": (yaml.safe_dump(_variant(["bounds"], _DELETE)), ["bounds", "missing"]),
    "missing fleet goal": (yaml.safe_dump(_variant(["fleet", "goal"], _DELETE)), ["fleet.goal"]),
    "start inside an obstacle": (
        yaml.safe_dump(_variant(["fleet", "start", 3], [5, 3, 1, 0])),
        ["fleet.start", "robot 3", "obstacle 0"],
    ),
    "start outside bounds": (
        yaml.safe_dump(_variant(["fleet", "start", 0], [-1, 1, 1, 0])),
        ["fleet.start", "robot 0", "outside"],
    ),
    "goal disconnected": (
        yaml.safe_dump(_variant(["fleet", "goal", 3], [9.5, 5.5, 1, 0])),
        ["fleet.goal", "lambda2"],
    ),
    "robots in the alpha cylinder": (
        yaml.safe_dump(_variant(["fleet", "start", 1], [1.2, 1.2, 1.3, 0])),
        ["fleet.start", "robots 0 and 1"],
    ),
    "NaN in start": (
        yaml.safe_dump(_variant(["fleet", "start", 0, 0], float("nan"))),
        ["fleet.start[0][0]", "finite"],
    ),
    "NaN in flow style": (
        "name: tiny\nbounds: {min: [0, 0, 0], max: [10, 6, 3]}\n"
        "fleet:\n  start: [[1, 1, .nan, 0], [1, 3, 1, 0]]\n  goal: [[7, 1, 1, 0], [7, 3, 1, 0]]\n",
        ["fleet.start[0][2]", "finite"],
    ),
    "bad yaml syntax": ("name: tiny\nbounds: {min: [0, 0, 0], max: [10, 6, 3]\n", ["YAML"]),
    "not a mapping": ("- 1\n- 2\n", ["mapping"]),
    "empty file": ("", ["empty"]),
    "wrong start shape": (
        yaml.safe_dump(_variant(["fleet", "start", 2], [3, 1, 1])),
        ["fleet.start[2]", "4 numbers"],
    ),
    "start and goal robot counts differ": (
        yaml.safe_dump(_variant(["fleet", "goal"], [[7, 1, 1, 0], [7, 3, 1, 0], [9, 1, 1, 0]])),
        ["fleet", "4 robots", "3"],
    ),
    "empty bounds": (yaml.safe_dump(_variant(["bounds", "max"], [10, 0, 3])), ["bounds", "min y"]),
    "negative size": (
        yaml.safe_dump(_variant(["obstacles", 0, "size"], [1, -1, 3])),
        ["obstacles[0].size[1]"],
    ),
    "bad gcm ramp": (yaml.safe_dump(_variant(["gcm"], {"d_m": 0.6})), ["d_m", "d_M"]),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_scenario_rejected_by_cli(capsys, tmp_path, case):
    text, expected = MALFORMED[case]
    f = tmp_path / "bad_scenario.yaml"
    f.write_text(text)
    code, out, err = run(capsys, "inspect", str(f))
    assert code == 2, f"{case}: exit {code}, stderr {err!r}"
    assert "Traceback" not in err
    assert "bad_scenario.yaml" in err, err
    for s in expected:
        assert s in err, f"{case}: {s!r} not in {err!r}"
    assert out == ""


def test_base_of_malformed_battery_is_valid(capsys, tmp_path):
    f = tmp_path / "ok.yaml"
    f.write_text(yaml.safe_dump(BASE))
    code, _, err = run(capsys, "inspect", str(f))
    assert code == 0, err


# ----------------------------------------------------------------------------- subprocess


def test_module_runs_as_subprocess(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    ok = subprocess.run(
        [sys.executable, "-m", "gcm_env.cli", "inspect", "academic", "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        env=env,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["lambda2"] == pytest.approx(2.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_variant(["fleet", "start", 3], [5, 3, 1, 0])))
    r = subprocess.run(
        [sys.executable, "-m", "gcm_env.cli", "inspect", str(bad)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        env=env,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "obstacle 0" in r.stderr


# ----------------------------------------------------------------------------- plotting (show)


def test_show_output_has_usual_permissions(capsys, tmp_path):
    from gcm_env.atomic import default_file_mode

    out = tmp_path / "o.png"
    assert main(["show", "open", "--out", str(out)]) == 0
    assert out.stat().st_mode & 0o777 == default_file_mode()
    f = tmp_path / "g.yaml"
    assert main(["generate", "forest", "--seed", "0", "--out", str(f)]) == 0
    assert f.stat().st_mode & 0o777 == default_file_mode()


def test_box_faces_apply_yaw():
    from gcm_env.plotting import box_faces
    from gcm_env.scenario import Box

    faces = box_faces(Box([1.0, 2.0, 3.0], [2.0, 1.0, 4.0], np.pi / 2))
    assert faces.shape == (6, 4, 3)
    corners = np.unique(faces.reshape(-1, 3).round(9), axis=0)
    assert len(corners) == 8
    # a quarter turn swaps the x and y extents
    np.testing.assert_allclose(corners.min(axis=0), [0.5, 1.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(corners.max(axis=0), [1.5, 3.0, 5.0], atol=1e-9)


def test_draw_fleet_draws_one_line_per_weighted_link():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from gcm_env.plotting import draw_fleet, draw_obstacles

    s = load_scenario("forest")
    ax = Figure().add_subplot(projection="3d")
    assert len(draw_obstacles(ax, s)) == len(s.obstacles)
    a = np.array([[0, 0.5, 0, 0], [0.5, 0, 1, 0], [0, 1, 0, 1e-6], [0, 0, 1e-6, 0]])
    drawn = draw_fleet(ax, s.start, a)
    assert len(drawn["links"]) == 2  # 0-1 and 1-2; 2-3 is below min_weight
    with pytest.raises(ValueError, match="adjacency"):
        draw_fleet(ax, s.start, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        draw_fleet(ax, np.zeros((4, 2)))


def test_draw_obstacles_scales_to_the_vertices_not_to_matplotlibs_padding(monkeypatch):
    """matplotlib pads a collection's ragged faces with ``np.empty``: padding that happens to
    hold garbage must not reach the axes' limits (it once failed ``draw_fleet``'s ``get_zlim``
    with "Axis limits cannot be NaN or Inf")."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from gcm_env.plotting import draw_fleet, draw_obstacles

    real_empty = np.empty

    def garbage_empty(shape, dtype=float, **kwargs):
        out = real_empty(shape, dtype=dtype, **kwargs)
        if out.dtype.kind == "f":
            out.fill(1e308)
        return out

    s = load_scenario("forest")
    ax = Figure().add_subplot(projection="3d")
    monkeypatch.setattr(np, "empty", garbage_empty)
    draw_obstacles(ax, s)
    monkeypatch.undo()
    lo, hi = np.asarray(s.bounds.lo, float), np.asarray(s.bounds.hi, float)
    limits = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    slack = 0.1 * (hi - lo)  # the axes' margins
    assert (limits[:, 0] >= lo - slack).all() and (limits[:, 1] <= hi + slack).all(), limits
    draw_fleet(ax, s.start)


def test_unwritable_output_exit_2(capsys, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    code, _, err = run(capsys, "show", "open", "--out", str(blocker / "fig.png"))
    assert code == 2
    assert "a_file" in err and "Traceback" not in err


def test_debug_env_reraises(monkeypatch):
    monkeypatch.setenv("GCM_DEBUG", "1")
    with pytest.raises(ValueError, match="robot 0"):
        main(["inspect", "academic", "--positions", "1,2;3,4,5"])
