"""`gcm plan` and `gcm plot` as subprocesses: exit codes 0 / 3 / 2, PLAN.json contents."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines.cli import build_parser, sample_trajectory
from baselines.planning.trajectory import time_parameterise
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import load_scenario
from tests.conftest import enclosed_goal_dict

ROOT = Path(__file__).resolve().parent.parent

KEYS = {
    "scenario",
    "seed",
    "waypoints",
    "times",
    "lambda2",
    "cost",
    "stats",
    "raw_waypoints",
    "planner",
    "sampler",
    "params",
    "path",
    "average_cost",
}


def gcm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "baselines.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=ROOT,
    )


def enclosed_yaml(tmp_path: Path) -> Path:
    p = tmp_path / "enclosed.yaml"
    p.write_text(yaml.safe_dump(enclosed_goal_dict()))
    return p


def test_plan_writes_a_valid_plan(tmp_path):
    out = tmp_path / "plan.json"
    r = gcm(
        "plan",
        "academic",
        "--seed",
        "1",
        "--time-limit",
        "1000",
        "--max-iterations",
        "100000",
        "--neb-iters",
        "2",
        "--shortcut-iters",
        "50",
        "--shortcut-rounds",
        "1",
        "--dt",
        "0.2",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stdout
    plan = json.loads(out.read_text())
    assert KEYS <= set(plan)
    assert plan["scenario"] == "academic" and plan["seed"] == 1 and plan["planner"] == "trrt"
    q = np.array(plan["waypoints"])
    times = np.array(plan["times"])
    m, n = q.shape[0], q.shape[1]
    assert q.shape == (m, 4, 4) and times.shape == (m,)
    assert len(plan["lambda2"]) == m and len(plan["cost"]) == m
    assert times[0] == 0 and np.all(np.diff(times) > 0)
    s = load_scenario("academic")
    assert np.allclose(q[0, :, :3], s.start[:, :3]) and np.allclose(q[-1, :, :3], s.goal[:, :3])
    model = GCMModel.from_scenario(s)
    assert np.all(model.is_valid(q))
    ev = model.evaluate(q)
    assert np.allclose(plan["cost"], ev.cost) and np.allclose(plan["lambda2"], ev.lambda2)
    raw = np.array(plan["raw_waypoints"])
    assert raw.ndim == 3 and raw.shape[1:] == (n, 4)
    st = plan["stats"]
    assert st["planner"]["solved"] and st["planner"]["iterations"] > 0
    assert set(st["timings"]) == {"plan", "smooth", "shortcut", "trajectory", "total"}
    assert st["smoother"]["iterations"] == 2
    assert plan["params"]["neb_iters"] == 2 and plan["params"]["dt"] == 0.2
    assert plan["average_cost"]["smoothed"]["n_samples"] >= 200
    # the trajectory respects the speed limit (1 m/s) between samples
    v = np.linalg.norm(np.diff(q[:, :, :3], axis=0), axis=-1).max(axis=1) / np.diff(times)
    assert v.max() <= 1.0 + 1e-6

    figs = tmp_path / "figs"
    r2 = gcm("plot", str(out), "--out", str(figs))
    assert r2.returncode == 0, r2.stderr
    assert (figs / "paths.png").is_file() and (figs / "cost.png").is_file()


def test_no_path_exits_3_and_writes_nothing(tmp_path):
    out = tmp_path / "plan.json"
    r = gcm("plan", str(enclosed_yaml(tmp_path)), "--max-iterations", "300", "--out", str(out))
    assert r.returncode == 3, r.stderr
    assert "no path" in r.stderr and "iteration limit" in r.stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".plan*"))  # no temporary left behind


@pytest.mark.parametrize(
    "args, message",
    [
        (["plan", "no-such-scenario", "--out", "x.json"], "unknown scenario"),
        (["plan", "academic", "--time-limit", "0", "--out", "x.json"], "time-limit"),
        (["plan", "academic", "--neb-iters", "-1", "--out", "x.json"], "neb-iters"),
        (["plan", "academic", "--planner", "rrt*", "--out", "x.json"], "planner"),
        (["plan", "academic", "--seed", "abc", "--out", "x.json"], "seed"),
        (["plan", "academic"], "--out"),
        (["plot", "missing.json", "--out", "figs"], "no such plan"),
    ],
)
def test_bad_input_exits_2(tmp_path, args, message):
    args = [str(tmp_path / a) if a.endswith(".json") and a != "--out" else a for a in args]
    r = gcm(*args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert message in r.stderr
    assert not list(tmp_path.glob("*.json"))


def test_bad_scenario_file_exits_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nbounds: {min: [0, 0, 0], max: [1, 1, 1]}\nfleet: {start: []}\n")
    r = gcm("plan", str(bad), "--out", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "bad.yaml" in r.stderr


def test_parser_keeps_core_commands():
    parser = build_parser()
    names = set(parser.subcommands.choices)
    assert {"plan", "plot", "scenarios", "inspect"} <= names
    a = parser.parse_args(["plan", "academic", "--out", "p.json"])
    assert a.seed == 0 and a.time_limit == 60 and a.planner == "trrt" and a.sampler == "gcm"
    assert a.dt == 0.1 and a.neb_iters == 10


def test_sample_trajectory_includes_every_waypoint():
    path = np.zeros((4, 2, 4))
    path[:, 1, 0] = 2.0
    path[1, :, 1] = 1.0
    path[2, :, 1] = 1.0
    path[2, :, 0] += 1.0
    path[3, :, 0] += 1.0
    traj = time_parameterise(path)
    ts, q = sample_trajectory(traj, 0.3)
    for t_k in traj.times:
        assert np.min(np.abs(ts - t_k)) < 1e-9
    assert np.all(np.diff(ts) > 0) and math.isclose(ts[-1], traj.duration)
    assert np.allclose(q[-1], path[-1])


def _interrupt_after(args: list[str], delay: float) -> tuple[int, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "baselines.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    try:
        proc.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.slow
def test_ctrl_c_writes_best_so_far(tmp_path):
    """Ctrl-C: AT-RRT (a path exists) writes it and exits 0; T-RRT before a path exits 3."""
    out = tmp_path / "at.json"
    rc, err = _interrupt_after(
        ["plan", "open", "--planner", "atrrt", "--time-limit", "120", "--out", str(out)], 6.0
    )
    assert rc == 0, err
    plan = json.loads(out.read_text())
    assert plan["interrupted"] is True and plan["stats"]["planner"]["stop_reason"] == "stopped"
    out3 = tmp_path / "none.json"
    rc3, err3 = _interrupt_after(
        ["plan", str(enclosed_yaml(tmp_path)), "--time-limit", "120", "--out", str(out3)], 6.0
    )
    assert rc3 == 3, err3
    assert "stopped by request" in err3 and not out3.exists()


def test_out_is_checked_before_planning(tmp_path, monkeypatch, capsys):
    import baselines.planning.pipeline as pipeline
    from baselines.cli import main

    def must_not_run(*a, **k):
        raise AssertionError("planned although --out cannot be written")

    monkeypatch.setattr(pipeline, "run_pipeline", must_not_run)
    (tmp_path / "a_file").write_text("")
    out = tmp_path / "a_file" / "plan.json"  # its folder can never exist
    assert main(["plan", "academic", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and len(err.strip().splitlines()) == 1


def test_one_ctrl_c_after_the_search_keeps_the_plan(tmp_path, monkeypatch, capsys):
    """SIGINT as NEB starts (just after the search): the plan found is written, exit 0."""
    from baselines.cli import main
    from baselines.planning import neb

    original = neb.NEBSmoother.smooth

    def interrupted_smooth(self, *a, **k):
        os.kill(os.getpid(), signal.SIGINT)  # what one Ctrl-C does at this moment
        return original(self, *a, **k)

    monkeypatch.setattr(neb.NEBSmoother, "smooth", interrupted_smooth)
    out = tmp_path / "plan.json"
    args = ["plan", "open", "--max-iterations", "20000", "--time-limit", "1000", "--quiet"]
    rc = main([*args, "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    plan = json.loads(out.read_text())
    assert plan["interrupted"] is True
    # the first robot's moves of the sweep finished, then the sweep was cut (stop is polled
    # after every robot: a sweep of a large fleet is long)
    assert plan["stats"]["smoother"]["iterations"] == 0
    assert "interrupted" in capsys.readouterr().out


def test_plan_makes_the_output_folder(tmp_path):
    """`make plan` writes out/academic/plan.json on a fresh clone: missing folders are made."""
    from baselines.cli import main

    out = tmp_path / "new" / "deeper" / "plan.json"
    assert main(["plan", "open", "--max-iterations", "20000", "--neb-iters", "1", "-q",
                 "--out", str(out)]) == 0  # fmt: skip
    assert out.is_file()
