"""What the harness trusts (issue 16): nothing a planner returns or touches, nor a foreign file.

The planners are in ``tests/test_bench_planners.py``. Budgets are iterations; the wall-time
limits only back them up, except the hanging planner's, which is killed whatever the speed.
"""

from __future__ import annotations

import shutil
import sqlite3
import stat
from pathlib import Path

import pytest

from baselines.bench.db import BenchDB
from baselines.bench.report import report
from baselines.bench.runner import sweep
from baselines.bench.suite import resolve_scenarios
from baselines.cli import main as gcm

P = "test_bench_planners:"


def own_open(tmp_path: Path) -> list[tuple[str, str]]:
    """The ``open`` scenario copied into ``tmp_path`` (planners write their files beside it)."""
    (name, path), = resolve_scenarios("open")  # fmt: skip
    dst = tmp_path / "open.yaml"
    shutil.copy(path, dst)
    return [(name, str(dst))]


def run(db, planners, scenarios, seeds=(0,), **kw):
    kw = {"time_limit": 120.0, "max_iterations": 3000, "progress": False, "workers": 1} | kw
    return sweep(planners, scenarios, list(seeds), str(db), **kw)


def runs_of(db) -> list[dict]:
    with BenchDB(db) as d:
        return d.runs()


def test_a_planner_that_rewrites_its_problem_is_judged_on_the_parents_copy(tmp_path):
    db = tmp_path / "b.db"
    s = run(db, [P + "ReplacesScenario"], own_open(tmp_path))
    assert s.by_status == {"invalid path": 1}
    (r,) = runs_of(db)
    assert not r["solved"] and r["valid"] == 0 and "does not end at the goal" in r["message"]


def test_statistics_of_any_type_are_recorded_and_the_sweep_finishes(tmp_path):
    db = tmp_path / "b.db"
    s = run(db, [P + "OddStats", P + "NoPathOddMessage"], own_open(tmp_path), seeds=(0, 1))
    assert s.by_status == {"solved": 2, "no path": 2}
    odd = [r for r in runs_of(db) if r["planner"].endswith("OddStats")]
    for r in odd:
        assert r["solved"] and r["iterations"] is None and r["graph states"] is None
        assert r["accepted extensions"] == 5 and r["acceptance rate"] is None
        assert r["time to first solution"] is None  # NaN is no time
        assert '"visited": [1, 2, 3]' in r["stats"]
    con = sqlite3.connect(db)
    prog = con.execute("SELECT time, iterations FROM progress ORDER BY runid, time").fetchall()
    assert prog == [(0.1, None), (0.2, 3)] * 2  # the malformed entries dropped
    msg = [r["message"] for r in runs_of(db) if r["planner"].endswith("NoPathOddMessage")]
    assert msg == ['{"why": [1, 2]}'] * 2


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("no_such_module_e16:Planner", "cannot import 'no_such_module_e16'"),
        (P + "NoSuchClass", "has no 'NoSuchClass'"),
        (P + "BrokenConstructor", "RuntimeError: no licence"),
    ],
)
def test_a_spec_that_cannot_be_loaded_is_bad_input_before_any_run(tmp_path, capsys, spec, message):
    db = tmp_path / "b.db"
    with pytest.raises(ValueError, match=message):
        run(db, ["trrt", spec], own_open(tmp_path))
    assert not db.exists()  # nothing ran, nothing was recorded
    args = ["bench", "--planners", f"trrt,{spec}", "--scenarios", "open", "--db", str(db), "-q"]
    assert gcm(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not db.exists()


def test_crashed_runs_are_retried_on_resume(tmp_path):
    db = tmp_path / "b.db"
    scen = own_open(tmp_path)
    first = run(db, [P + "FailsOnce"], scen)
    assert first.by_status == {"crash": 1}
    again = run(db, [P + "FailsOnce"], scen)
    assert (again.skipped, again.ran, again.by_status) == (0, 1, {"solved": 1})
    (r,) = runs_of(db)  # the crash replaced, not kept beside the success
    assert r["status"] == "solved"
    third = run(db, [P + "FailsOnce"], scen)
    assert (third.skipped, third.ran) == (1, 0)


def _bench_db(tmp_path) -> Path:
    db = tmp_path / "b.db"
    run(db, ["trrt"], own_open(tmp_path), max_iterations=500)
    return db


def test_report_never_writes_and_one_line_for_a_foreign_or_damaged_file(tmp_path, capsys):
    foreign = tmp_path / "foreign.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE runs (x)")
    con.commit()
    con.close()
    empty = tmp_path / "empty.db"
    empty.write_bytes(b"")
    damaged = tmp_path / "damaged.db"
    data = bytearray(_bench_db(tmp_path).read_bytes())
    page = 4096 if len(data) > 8192 else 1024
    data[2 * page : 3 * page] = b"\xa5" * page  # a page of the tables overwritten
    damaged.write_bytes(bytes(data))
    for path, why in ((foreign, "no experiments table"), (empty, "no tables"),
                      (damaged, "damaged database")):  # fmt: skip
        before = path.read_bytes()
        with pytest.raises(ValueError, match=why):
            report(path)
        assert gcm(["bench-report", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("gcm bench-report: error:") and len(err.strip().splitlines()) == 1
        assert path.read_bytes() == before
        assert sorted(p.name for p in tmp_path.glob(path.name + "*")) == [path.name]  # no journal
    # a read-only database is reported (nothing needs writing)
    db = tmp_path / "b.db"
    db.chmod(stat.S_IRUSR)
    try:
        assert "| open | trrt | 1 |" in report(db)
    finally:
        db.chmod(stat.S_IRUSR | stat.S_IWUSR)


def test_sweep_refuses_a_database_of_another_schema(tmp_path):
    foreign = tmp_path / "foreign.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE notes (x)")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="not a benchmark database"):
        run(foreign, ["trrt"], own_open(tmp_path))
    con = sqlite3.connect(foreign)
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert tables == {"notes"}


def _dead(pid: int) -> bool:
    try:
        return "Z" in Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to see the child process")
def test_a_killed_run_takes_the_processes_it_started_with_it(tmp_path):
    import time

    db = tmp_path / "b.db"
    s = run(db, [P + "SpawnsAndHangs"], own_open(tmp_path), time_limit=1.0, grace_s=10.0)
    assert s.by_status == {"timeout": 1}
    pid = int((tmp_path / "child-0.pid").read_text())
    for _ in range(100):  # SIGKILL was sent before sweep returned; wait for it to be reaped
        if _dead(pid):
            break
        time.sleep(0.05)
    assert _dead(pid)


def test_the_parents_check_of_a_path_is_bounded():
    import numpy as np

    from baselines.bench.check import check_path
    from baselines.planning.pipeline import build_problem

    pb = build_problem("open")
    s = pb.scenario
    there = s.start + np.array([1.0, 0.0, 0.0, 0.0])
    zigzag = np.concatenate([np.stack([s.start, there] * 70_000), s.goal[None]])
    verdict = check_path(pb, zigzag)
    assert not verdict.valid and "too long to check" in verdict.reason
