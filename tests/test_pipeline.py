"""The planning chain (baselines/planning/pipeline.py): plan -> NEB -> shortcut -> trajectory.

Held by this file's own checks: every local path is densified here and checked with
``GCMModel.is_valid`` and the margin box; the trajectory by finite differences of sampled
positions. Every budget is in iterations (``time_limit=None``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.pipeline import PipelineConfig, build_problem, into_margin, run_pipeline
from baselines.planning.trajectory import TrajectoryLimits
from gcm_env.scenario import load_scenario, scenario_from_dict, scenario_to_dict

MARGIN = 0.05
CFG = PipelineConfig(
    time_limit=None, max_iterations=100_000, neb_iters=3, shortcut_iters=150, shortcut_rounds=1
)


def densify(path: np.ndarray, resolution: float = 0.05) -> np.ndarray:
    out = [path[:1, :, :3]]
    for k in range(len(path) - 1):
        a, b = path[k, :, :3], path[k + 1, :, :3]
        n = max(1, math.ceil(float(np.max(np.linalg.norm(b - a, axis=1))) / resolution))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None, None]
        out.append(a + t * (b - a))
    p = np.concatenate(out)
    return np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)


def margin_box(scenario, margin=MARGIN):
    lo, hi = scenario.bounds.lo + margin, scenario.bounds.hi - margin
    if scenario.planar is not None:
        lo[2], hi[2] = scenario.bounds.lo[2], scenario.bounds.hi[2]
    return lo, hi


def assert_valid(model, q: np.ndarray, box=None) -> None:
    ok = model.is_valid(q)
    assert ok.all(), f"{np.sum(~ok)} invalid configurations, first at {np.flatnonzero(~ok)[0]}"
    if box is not None:
        p = q[..., :3]
        assert np.all((p >= box[0] - 1e-12) & (p <= box[1] + 1e-12)), "a robot leaves the margin"


def assert_limits(traj, lim: TrajectoryLimits, dt: float = 2e-3) -> None:
    ts = np.arange(0.0, traj.duration, dt)
    q = traj.at(ts)
    v = np.linalg.norm(np.diff(q[..., :3], axis=0), axis=-1) / dt
    a = np.linalg.norm(np.diff(q[..., :3], 2, axis=0), axis=-1) / dt**2
    w = np.abs(np.diff(np.unwrap(q[..., 3], axis=0), axis=0)) / dt
    assert v.max() <= lim.v_max * (1 + 1e-6)
    assert w.max() <= lim.yaw_rate_max * (1 + 1e-6)
    assert np.percentile(a, 99.9) <= lim.a_max * 1.01
    dv = np.abs(np.diff(traj.velocity(ts)[..., :3], axis=0)).max()
    assert dv <= lim.a_max * dt * 1.05  # continuous velocity: no jump anywhere


@pytest.fixture(scope="module")
def academic():
    return CFG.build_problem("academic")


@pytest.fixture(scope="module")
def result(academic):
    r = run_pipeline(academic, CFG, seed=0)
    assert r.solved, r.failure
    return r


def test_the_chain_keeps_validity_and_the_margin(academic, result):
    s = academic.scenario
    box = margin_box(s)
    for p in (result.raw, result.smoothed, result.path):
        np.testing.assert_allclose(p[0, :, :3], s.start[:, :3])
        np.testing.assert_allclose(p[-1, :, :3], s.goal[:, :3])
        assert_valid(academic.model, densify(p), box)
    traj = result.trajectory
    ts = np.linspace(0.0, traj.duration, 4000)
    assert_valid(academic.model, traj.at(ts), box)  # the corner blends too
    np.testing.assert_allclose(traj.at(traj.duration)[:, :3], s.goal[:, :3], atol=1e-12)
    assert_limits(traj, CFG.limits)


def test_shortcuts_shorten_without_raising_the_average_cost(academic, result):
    c = result.stats["costs"]
    assert c["path"]["mean"] <= c["smoothed"]["mean"] <= c["raw"]["mean"]
    assert c["path"]["length"] <= c["smoothed"]["length"]
    assert set(result.stats["timings"]) == {"plan", "smooth", "shortcut", "trajectory", "total"}
    assert result.stats["smoother"]["iterations"] == 3 and not result.interrupted
    rounds = result.stats["shortcut"]["rounds"]
    assert len(rounds) == 1 and rounds[0]["shortcut"]["iterations"] <= 150


def test_same_seed_same_result(academic, result):
    again = run_pipeline(academic, CFG, seed=0)
    np.testing.assert_array_equal(again.path, result.path)
    assert again.trajectory.duration == result.trajectory.duration


def test_start_inside_the_margin_zone_is_moved_out_first():
    d = scenario_to_dict(load_scenario("open"))
    start = np.array(d["fleet"]["start"], dtype=float)
    d["bounds"]["min"][0] = float(start[:, 0].min()) - 0.02  # a robot 2 cm from the wall
    s = scenario_from_dict(d)
    cfg = PipelineConfig(
        time_limit=None, max_iterations=20_000, neb_iters=2, shortcut_iters=50, shortcut_rounds=1
    )
    pb = cfg.build_problem(s)
    moved, was_moved = into_margin(pb, s.start)
    assert was_moved and np.all(moved[:, 0] >= s.bounds.lo[0] + MARGIN)
    r = run_pipeline(pb, cfg, seed=0)
    assert r.solved, r.failure
    assert r.stats["start_moved"] and not r.stats["goal_moved"]
    np.testing.assert_allclose(r.path[0], s.start)
    np.testing.assert_allclose(r.path[1, :, :3], moved[:, :3])
    assert_valid(pb.model, densify(r.path))  # the scenario's own bounds everywhere
    assert_valid(pb.model, densify(r.path[1:]), margin_box(s))  # the margin after the move
    ts = np.linspace(0, r.trajectory.duration, 2000)
    assert_valid(pb.model, r.trajectory.at(ts))


def test_stop_ends_the_chain_with_what_was_found(academic):
    seen = []

    def progress(stage, done, total, info):
        seen.append(stage)

    r = run_pipeline(academic, CFG, seed=0, stop=lambda: "smooth" in seen, progress=progress)
    assert r.solved and r.interrupted
    assert r.stats["smoother"]["iterations"] == 1  # the sweep in progress finished
    assert "skipped" in r.stats["shortcut"]["rounds"][0]["shortcut"]
    assert_valid(academic.model, densify(r.path))


def test_planar_paths_stay_on_their_plane():
    cfg = PipelineConfig(
        time_limit=None, max_iterations=100_000, neb_iters=2, shortcut_iters=100, shortcut_rounds=1
    )
    pb = cfg.build_problem("planar_academic")
    r = run_pipeline(pb, cfg, seed=0)
    assert r.solved, r.failure
    h = pb.scenario.planar.height
    ts = np.linspace(0, r.trajectory.duration, 2000)
    for q in (r.path, r.trajectory.at(ts)):
        assert np.all(q[..., 2] == pytest.approx(h, abs=1e-12))
    assert_valid(pb.model, densify(r.path), margin_box(pb.scenario))
    assert np.abs(r.trajectory.velocity(ts)[..., 2]).max() < 1e-12


def test_bad_configurations_are_refused(academic):
    with pytest.raises(ValueError, match="time_limit and/or max_iterations"):
        PipelineConfig(time_limit=None, max_iterations=None)
    with pytest.raises(ValueError, match="margin"):
        PipelineConfig(margin=-1.0)
    with pytest.raises(ValueError, match="planner"):
        PipelineConfig(planner="nope")
    with pytest.raises(ValueError, match="margin"):
        run_pipeline(build_problem("academic", margin=0.0), CFG)
    with pytest.raises(ValueError, match="no room"):
        build_problem("academic", margin=100.0)
    r = run_pipeline(academic, CFG, start=np.full((4, 4), 50.0))
    assert not r.solved and "start" in r.failure
