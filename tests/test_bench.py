"""The planner evaluation harness (baselines/bench): planners, checks, database, resume, report.

Budgets are iterations (a generous wall-time limit only backs them up), so the outcomes do not
depend on the machine's speed; the one wall-time budget is the hanging planner's, which is
killed whatever the speed.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.bench.db import BenchDB
from baselines.bench.planner import MOVE3D, PRESETS, parse_spec
from baselines.bench.report import mean_ci, report, wilson
from baselines.bench.runner import sweep
from baselines.bench.suite import SUITES, resolve_scenarios
from baselines.cli import main as gcm

HERE = Path(__file__).resolve().parent
OPEN = resolve_scenarios("open")
ENCLOSED = resolve_scenarios("enclosed")
# the figures that must not depend on workers or backend (times do)
DETERMINISTIC = ("planner", "scenario", "seed", "status", "solved", "valid", "iterations",
                 "graph states", "solution cost", "solution length", "solution waypoints",
                 "accepted extensions", "extension attempts")  # fmt: skip


def runs_of(db_path) -> list[dict]:
    with BenchDB(db_path) as db:
        return db.runs()


def deterministic(db_path) -> list[tuple]:
    return sorted(tuple(r[k] for k in DETERMINISTIC) for r in runs_of(db_path))


def run(db, planners, scenarios=OPEN, seeds=(0, 1), **kw):
    kw = {"time_limit": 120.0, "max_iterations": 3000, "progress": False} | kw
    return sweep(planners, scenarios, list(seeds), str(db), **kw)


def test_user_planner_by_module_and_class(tmp_path):
    db = tmp_path / "b.db"
    s = run(db, ["test_bench_planners:WrappedTRRT", "trrt"], seeds=[0], workers=2)
    assert s.by_status == {"solved": 2}
    rs = runs_of(db)
    assert [r["planner"] for r in rs] == ["test_bench_planners:WrappedTRRT", "trrt"]
    # the same planner under two names: the same path, the same score
    assert rs[0]["solution cost"] == rs[1]["solution cost"] and rs[0]["solution cost"] > 0


def test_hanging_planner_is_killed_and_recorded_as_timeout(tmp_path):
    db = tmp_path / "b.db"
    s = run(db, ["test_bench_planners:Hangs"], seeds=[0], time_limit=1.0, grace_s=6.0)
    assert s.by_status == {"timeout": 1}
    (r,) = runs_of(db)
    assert r["status"] == "timeout" and not r["solved"] and "killed after 7" in r["message"]


def test_rejected_claim_is_invalid_and_an_exception_a_crash(tmp_path):
    db = tmp_path / "b.db"
    planners = ["test_bench_planners:ClaimsThroughObstacle", "test_bench_planners:Raises"]
    run(db, planners, resolve_scenarios("academic"), [0], workers=2)
    bad, crash = runs_of(db)
    assert bad["status"] == "invalid path" and not bad["solved"] and bad["valid"] == 0
    assert "local path 0 is invalid" in bad["message"] and bad["solution cost"] is None
    assert crash["status"] == "crash" and "RuntimeError: user planner bug" in crash["message"]


def test_unsolvable_scenario_is_no_path_for_every_planner(tmp_path):
    db = tmp_path / "b.db"
    planners = ["trrt", "trrt-mono", "move3d", "atrrt", "trrt-standard"]
    run(db, planners, ENCLOSED, [0], max_iterations=400, workers=2)
    rs = runs_of(db)
    assert [r["planner"] for r in rs] == planners
    for r in rs:
        assert r["status"] == "no path" and not r["solved"] and r["valid"] is None, r


def test_unsolvable_scenario_is_no_path_for_ompl(tmp_path):
    from baselines.bench.ompl_peer import ompl_python

    if ompl_python() is None:
        pytest.skip("no .venv-ompl (see baselines/bench/ompl_peer.py): OMPL peer not checked")
    db = tmp_path / "b.db"
    run(db, ["ompl-trrt"], ENCLOSED, [0], time_limit=2.0)
    (r,) = runs_of(db)
    assert r["status"] == "no path", r["message"]


@pytest.mark.slow
def test_one_and_two_workers_give_identical_results(tmp_path):
    planners = ["trrt", "test_bench_planners:WrappedTRRT"]
    run(tmp_path / "1.db", planners, workers=1)
    run(tmp_path / "2.db", planners, workers=2)
    assert deterministic(tmp_path / "1.db") == deterministic(tmp_path / "2.db")
    assert len(deterministic(tmp_path / "1.db")) == 4


@pytest.mark.slow
def test_ray_gives_identical_results(tmp_path):
    ray = pytest.importorskip("ray")
    run(tmp_path / "local.db", ["trrt"], workers=2)
    path = os.pathsep.join([str(HERE), str(HERE.parent), os.environ.get("PYTHONPATH", "")])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path.rstrip(os.pathsep)}})  # fmt: skip
    try:
        run(tmp_path / "ray.db", ["trrt"], ray=True)
    finally:
        ray.shutdown()
    assert deterministic(tmp_path / "local.db") == deterministic(tmp_path / "ray.db")


def test_interrupted_sweep_resumes(tmp_path):
    db = tmp_path / "b.db"
    first = run(db, ["trrt"], seeds=[0])
    assert (first.ran, first.skipped) == (1, 0)
    again = run(db, ["trrt"], seeds=[0, 1])
    assert (again.total, again.skipped, again.ran) == (2, 1, 1)
    assert [r["seed"] for r in runs_of(db)] == [0, 1]
    with pytest.raises(ValueError, match="time limit"):
        run(db, ["trrt"], seeds=[0], time_limit=5.0)  # not comparable with what is recorded


def test_database_has_ompl_tables_and_the_post_processing(tmp_path):
    db = tmp_path / "b.db"
    run(db, ["trrt+neb+shortcut"], seeds=[0])
    con = sqlite3.connect(db)
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"experiments", "plannerConfigs", "runs", "progress", "enums"} <= tables
    (status,) = con.execute("SELECT status FROM runs").fetchone()
    assert con.execute("SELECT description FROM enums WHERE value=?", (status,)).fetchone()
    (r,) = runs_of(db)
    assert r["solved"] and r["simplified solution cost"] is not None
    assert r["simplified solution cost"] <= r["solution cost"] + 1e-9
    assert r["smoothing gain"] == pytest.approx(
        1 - r["simplified solution cost"] / r["solution cost"]
    )


def test_move3d_preset_and_both_acceptance_measures(tmp_path):
    assert PRESETS["move3d"] == ("trrt-mono", "gcm", MOVE3D)
    assert MOVE3D == {
        "bidirectional": False,
        "connect": "direct",
        "goal_climb": False,
        "restarts": False,  # the paper's single search
    }
    db = tmp_path / "b.db"
    run(db, ["move3d+samples", "move3d-standard+samples"], seeds=[0], max_iterations=500)
    for r in runs_of(db):
        assert 0 < r["valid samples"] <= r["samples"]
        assert 0 <= r["accepted extensions"] <= r["extension attempts"]
        assert r["acceptance rate"] == pytest.approx(
            r["accepted extensions"] / r["extension attempts"]
        )
    rate = {r["planner"]: r["valid sample rate"] for r in runs_of(db)}
    assert rate["move3d+samples"] > rate["move3d-standard+samples"]  # why GCM shooting exists


def test_report_tables_and_plots(tmp_path):
    db = tmp_path / "b.db"
    run(db, ["trrt", "trrt-mono"], OPEN + ENCLOSED, [0], max_iterations=400, workers=2)
    text = report(db, out=tmp_path / "r.md", plot_dir=tmp_path / "plots", peer="trrt")
    assert (tmp_path / "r.md").read_text() == text
    assert "| open | trrt-mono | 1 |" in text and "| enclosed | trrt | 1 | 0/1" in text
    assert "trrt-mono / trrt" in text
    for name in ("time.png", "cost.png", "success.png", "cost_time.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 1000
    with pytest.raises(ValueError, match="no runs of that planner"):
        report(db, peer="ompl-trrt")


def test_statistics():
    lo, hi = wilson(3, 3)
    assert 0.4 < lo < 0.5 and hi == 1.0
    assert wilson(0, 0) == (0.0, 1.0)
    m, h = mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and h == pytest.approx(4.303 * 1.0 / 3**0.5)
    assert mean_ci([]) == (None, None)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nope", "unknown planner 'nope'"),
        ("trrt+smooth", "unknown post-processing 'smooth'"),
        ("trrt+neb0", "NEB sweeps must be >= 1"),
        ("ompl-trrt+samples", "+samples only applies"),
        ("", "empty planner name"),
    ],
)
def test_bad_specs(spec, message):
    with pytest.raises(ValueError, match=message.replace("+", r"\+")):
        parse_spec(spec)


def test_spec_parsing():
    s = parse_spec("pkg.mod:Cls+neb25+shortcut")
    assert (s.base, s.neb_iters, s.shortcut, s.simplified) == ("pkg.mod:Cls", 25, True, True)


def test_suites_resolve():
    names = [n for n, _ in resolve_scenarios("full")]
    assert {"enclosed", "planar_open", "fleet-2", "fleet-8", "dense-0.08"} <= set(names)
    assert len(resolve_scenarios("quick")) == len(SUITES["quick"])
    with pytest.raises(ValueError, match="unknown scenario 'atlantis'"):
        resolve_scenarios("open,atlantis")


def test_cli_bench_and_report(tmp_path, capsys):
    db = tmp_path / "c.db"
    args = ["bench", "--planners", "trrt", "--scenarios", "open", "--seeds", "1",
            "--max-iterations", "2000", "--time-limit", "600", "--db", str(db), "-q"]  # fmt: skip
    assert gcm(args) == 0
    assert "1 runs, 0 already recorded, 1 run now (solved 1)" in capsys.readouterr().out
    assert gcm(args) == 0
    assert "1 already recorded, 0 run now" in capsys.readouterr().out
    assert gcm(["bench-report", str(db)]) == 0
    assert "| open | trrt | 1 | 1/1" in capsys.readouterr().out
    assert gcm(["bench", "--planners", "trrt+bogus", "--db", str(db)]) == 2
    assert "unknown post-processing 'bogus'" in capsys.readouterr().err
    assert gcm(["bench-report", str(tmp_path / "none.db")]) == 2


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the run processes")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_kills_the_runs_and_the_sweep_resumes(tmp_path, sig):
    db = tmp_path / "i.db"
    cmd = [sys.executable, "-m", "baselines.cli", "bench", "--planners", "trrt", "--scenarios",
           "enclosed", "--seeds", "3", "--time-limit", "300", "--workers", "2", "--db", str(db),
           "-q"]  # fmt: skip
    p = subprocess.Popen(
        cmd,
        cwd=HERE.parent,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    runs: list[int] = []
    for _ in range(1200):  # until two runs are going (bounded poll, not a speed assumption)
        runs = [g for c in _children(p.pid) for g in _children(c)]
        if len(runs) >= 2:
            break
        time.sleep(0.1)
    assert len(runs) >= 2
    p.send_signal(sig)
    assert p.wait(timeout=120) == 130
    assert "rerun the same command to resume" in p.stderr.read()
    for pid in runs:
        assert not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text()
    assert runs_of(db) == []  # nothing finished: nothing half-recorded
