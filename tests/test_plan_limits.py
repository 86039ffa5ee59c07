"""gcm plan at the edges (issue 16): a goal that is the start, a goal a hair from it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from baselines.cli import main as gcm
from gcm_env.scenario import load_scenario, scenario_to_dict


def _with_goal_offset(tmp_path, dx: float | None):
    d = scenario_to_dict(load_scenario("academic"))
    d["fleet"]["goal"] = [list(r) for r in d["fleet"]["start"]]
    if dx is not None:
        d["fleet"]["goal"][0][0] += dx
    path = tmp_path / "still.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def test_a_goal_that_is_the_start_is_refused_in_one_line(tmp_path, capsys):
    scen = _with_goal_offset(tmp_path, None)
    out = tmp_path / "p.json"
    assert gcm(["plan", str(scen), "--max-iterations", "100", "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"gcm plan: error: {scen}: fleet.goal is fleet.start: nothing to plan"
    assert not out.exists()


@pytest.mark.parametrize("dx", [1e-8, 1e-3])
def test_a_goal_a_hair_from_the_start_gives_a_plan_that_plots(tmp_path, dx):
    scen = _with_goal_offset(tmp_path, dx)
    out = tmp_path / "p.json"
    args = ["plan", str(scen), "--max-iterations", "100", "--time-limit", "600", "--out", str(out)]
    assert gcm([*args, "-q"]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["waypoints"]) >= 2 and len(doc["path"]) >= 2 and doc["duration"] > 0
    assert gcm(["plot", str(out), "--out", str(tmp_path / "fig")]) == 0


def test_the_pipeline_gets_the_commands_budget_less_what_follows_it(tmp_path):
    scen = _with_goal_offset(tmp_path, 1e-3)
    out = tmp_path / "p.json"
    args = ["plan", str(scen), "--max-iterations", "100", "--time-limit", "600", "--out", str(out)]
    assert gcm([*args, "-q"]) == 0
    params = json.loads(out.read_text())["params"]
    assert params["command_time_limit"] == 600
    assert 0.25 * 600 <= params["time_limit"] < 600


class CountingStop:
    """A stop callback that says stop from its ``after``-th call on, or once ``stage`` began."""

    def __init__(self, after: int | None = None, stage: str | None = None) -> None:
        self.calls, self.after, self.stage, self.seen = 0, after, stage, False

    def __call__(self) -> bool:
        self.calls += 1
        return self.seen or (self.after is not None and self.calls >= self.after)

    def progress(self, stage: str, *_) -> None:
        self.seen = self.seen or stage == self.stage


def test_the_search_polls_stop_every_iteration():
    from baselines.bench.suite import resolve_scenarios
    from baselines.planning.pipeline import PipelineConfig, run_pipeline

    ((_, enclosed),) = resolve_scenarios("enclosed")  # no path: only stop can end the search
    cfg = PipelineConfig(time_limit=None, max_iterations=10**9)
    stop = CountingStop(after=40)
    res = run_pipeline(enclosed, cfg, seed=0, stop=stop)
    st = res.stats["planner"]
    assert not res.solved and st["stop_reason"] == "stopped"
    assert st["iterations"] < 40 <= stop.calls


def test_neb_and_shortcuts_poll_stop():
    from baselines.planning.pipeline import PipelineConfig, run_pipeline

    cfg = PipelineConfig(time_limit=None, max_iterations=3000, neb_iters=10_000)
    stop = CountingStop(stage="smooth")
    res = run_pipeline("open", cfg, seed=0, stop=stop, progress=stop.progress)
    assert res.solved and res.interrupted
    assert 1 <= res.stats["smoother"]["iterations"] <= 2  # of 10 000 asked
    assert all("skipped" in r.get("shortcut", {}) for r in res.stats["shortcut"]["rounds"])


def test_a_neb_sweep_polls_stop_after_every_robot():
    """A sweep of N robots x M waypoints is long for a large fleet: stop is polled inside it."""
    from baselines.planning.neb import NEBSmoother
    from baselines.planning.pipeline import build_problem, make_planner

    pb = build_problem("open")
    res = make_planner(pb, "trrt").solve(
        pb.scenario.start, pb.scenario.goal, max_iterations=3000, rng=np.random.default_rng(0)
    )
    assert res.solved and len(res.path) >= 3
    neb = NEBSmoother(pb.checker, pb.objective)
    full = neb.smooth(res.path, 1, np.random.default_rng(0))
    stop = CountingStop(after=2)  # after the second robot's moves of the first sweep
    cut = neb.smooth(res.path, 1000, np.random.default_rng(0), stop=stop)
    assert stop.calls == 2 and cut.iterations == 0
    assert 0 < cut.moves_tried < full.moves_tried  # half a sweep of the four robots
    assert pb.checker.check_path(cut.path)[0]


def test_the_same_paths_cost_is_computed_once():
    from baselines.planning.cost import GCMObjective
    from baselines.planning.pipeline import build_problem

    pb = build_problem("open")

    class Counting:
        calls = 0

        def cost(self, q):
            Counting.calls += 1
            return pb.model.cost(q)

    obj = GCMObjective(Counting(), pb.space)
    path = np.stack([pb.scenario.start, pb.scenario.goal])
    first = obj.path_cost(path)
    assert obj.path_cost(path.copy()) == first and Counting.calls == 1
    other = path.copy()
    other[1, 0, 0] -= 0.01
    assert obj.path_cost(other) != first and Counting.calls == 2
