"""Every stage after the search keeps the time limit at any fleet size (issue 16).

The cases are forced without timing anything: a deadline already past, a budget of 1e-9 s, a
time law made to run out of time. What each must do then: the path-cost sample count is capped,
NEB keeps the resampled path, the greedy connect stops, the time law stops at every waypoint.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.planning import pipeline as pipeline_module
from baselines.planning.cost import GCMObjective
from baselines.planning.neb import NEBParams, NEBSmoother
from baselines.planning.pipeline import PipelineConfig, build_problem, make_planner, run_pipeline
from baselines.planning.trajectory import Trajectory, TrajectoryTimeout, blended_trajectory
from gcm_env.jsonsafe import json_safe
from gcm_env.scenario import load_scenario


@pytest.fixture(scope="module")
def open_problem():
    return build_problem(load_scenario("open"))


def _line(problem, n: int = 6) -> np.ndarray:
    sc = problem.scenario
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    return sc.start[None] + t * (sc.goal - sc.start)[None]


def test_the_objective_caps_its_samples(open_problem):
    obj = open_problem.objective
    path = _line(open_problem)
    n = obj.n_samples_for(path)
    capped = obj.capped(obj.min_samples)
    assert capped is not obj and capped.max_samples == obj.min_samples
    assert capped.n_samples_for(path) == min(n, obj.min_samples)
    assert capped.path_cost(path).n_samples == capped.n_samples_for(path)
    assert obj.capped(None) is obj  # no cap: the same objective
    assert obj.capped(1).max_samples == obj.min_samples  # never under min_samples
    with pytest.raises(ValueError, match="max_samples"):
        GCMObjective(obj.model, obj.space, max_samples=obj.min_samples - 1)


def test_a_time_limited_pipeline_records_its_cap(open_problem):
    cfg = PipelineConfig(time_limit=30.0, neb_iters=1, shortcut_iters=20, shortcut_rounds=1)
    res = run_pipeline(open_problem, cfg, seed=0)
    assert res.solved
    cap = res.stats["path_cost_max_samples"]
    assert isinstance(cap, int) and cap >= open_problem.objective.min_samples
    assert all(c["n_samples"] <= cap for c in res.stats["costs"].values())
    untimed = run_pipeline(open_problem, PipelineConfig(time_limit=None, max_iterations=10_000))
    assert untimed.stats["path_cost_max_samples"] is None


def test_a_blended_trajectory_past_its_deadline_raises(open_problem):
    path = _line(open_problem, 4)
    path[1, :, 1] += 0.5  # a corner to blend
    with pytest.raises(TrajectoryTimeout, match="no time left"):
        blended_trajectory(
            path,
            None,
            open_problem.checker.is_valid_batch,
            deadline=0.0,  # long past
        )


def test_the_pipeline_stops_at_every_waypoint_when_the_time_law_runs_out(open_problem, monkeypatch):
    def out_of_time(*args, **kwargs):
        raise TrajectoryTimeout("no time left for checking the corner blends")

    monkeypatch.setattr(pipeline_module, "blended_trajectory", out_of_time)
    cfg = PipelineConfig(time_limit=30.0, neb_iters=1, shortcut_iters=20, shortcut_rounds=1)
    res = run_pipeline(open_problem, cfg, seed=0)
    assert res.solved
    assert res.stats["trajectory"]["blend_skipped"] == "no time left for checking the corner blends"
    traj = res.trajectory  # time_parameterise's: straight local paths, through every waypoint
    assert type(traj) is Trajectory and np.allclose(traj.at(traj.times), traj.waypoints)


def test_neb_out_of_time_keeps_the_path_whole(open_problem):
    pb = open_problem
    sc = pb.scenario
    planned = make_planner(pb, "trrt").solve(
        sc.start, sc.goal, time_limit=None, max_iterations=10_000, rng=0
    )
    path = np.array(planned.path)
    smoother = NEBSmoother(pb.checker, pb.objective, NEBParams())
    assert np.array_equal(smoother.prepare(path, deadline=0.0), path)  # nothing resampled
    assert len(smoother.prepare(path)) > len(path)  # with time, it resamples
    r = smoother.smooth(path, 5, np.random.default_rng(0), time_limit=1e-9)
    assert r.iterations == 0 and r.moves_tried == 0
    assert pb.checker.check_path(r.path)[0]
    assert np.array_equal(r.path[0], path[0]) and np.array_equal(r.path[-1], path[-1])


def test_the_first_greedy_connect_keeps_the_time_limit(open_problem):
    pb = open_problem
    planner = make_planner(pb, "trrt")
    res = planner.solve(pb.scenario.start, pb.scenario.goal, time_limit=1e-9, rng=0)
    assert not res.solved and res.stats.stop_reason == "time_limit"
    assert res.stats.connect_nodes == 0  # its first step already found the time up
    again = planner.solve(pb.scenario.start, pb.scenario.goal, time_limit=None, max_iterations=10)
    assert again.stats.connect_nodes > 0  # untimed, the same connect grows


def test_json_safe_lists_arrays_as_before():
    a = np.array([[1.5, 2.0], [3.0, np.nan]])
    assert json_safe(a) == [[1.5, 2.0], [3.0, None]]
    assert json_safe(np.array([1.0, np.inf])) == [1.0, None]
    out = json_safe({"f": np.arange(3.0), "i": np.arange(2), "b": np.array([True, False])})
    assert out == {"f": [0.0, 1.0, 2.0], "i": [0, 1], "b": [True, False]}
    assert all(type(v) is float for v in out["f"]) and all(type(v) is int for v in out["i"])
