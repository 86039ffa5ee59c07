"""The planner expert: limits, the diff-drive path, success and determinism in the envs."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import gcm_env  # noqa: F401 - registers the ids
from baselines.planning.pipeline import PipelineConfig
from baselines.policies.expert import ExpertConfig, ExpertPolicy, env_limits


def run_expert(env_id: str, seed: int, config: ExpertConfig | None = None, **make_kwargs):
    env = gym.make(env_id, **make_kwargs)
    policy = ExpertPolicy(config)
    obs, info = env.reset(seed=seed)
    policy.reset(env, seed)
    lam_min = env.unwrapped.sim.scenario.gcm.lambda2_min
    lams, actions = [info["lambda2"]], []
    while True:
        a = policy.act(obs)
        assert a.shape == env.action_space.shape and np.all(np.abs(a) <= 1)
        actions.append(a)
        obs, _, terminated, truncated, info = env.step(a)
        lams.append(info["lambda2"])
        if terminated or truncated:
            break
    env.close()
    return info, np.array(lams), np.array(actions), lam_min, policy


def test_env_limits_follow_the_dynamics():
    env = gym.make("gcm_env/Academic-v0")
    env.reset(seed=0)
    dyn = env.unwrapped.sim.dynamics
    lim = env_limits(dyn, 0.5)
    assert lim.v_max == pytest.approx(0.5 * dyn.v_max)
    assert lim.a_max == pytest.approx(0.5 * dyn.a_max)
    assert lim.yaw_rate_max == pytest.approx(0.5 * dyn.yaw_rate_max)
    assert lim.yaw_acc_max == pytest.approx(0.5 * dyn.yaw_acc_max)
    env = gym.make("gcm_env/PlanarAcademicDiffDrive-v0")
    env.reset(seed=0)
    dyn = env.unwrapped.sim.dynamics
    assert env_limits(dyn).yaw_acc_max == pytest.approx(dyn.yaw_acc_max)


def test_reset_needs_a_reset_gcm_env():
    with pytest.raises(ValueError, match="reset"):
        ExpertPolicy().reset(object(), 0)
    with pytest.raises(RuntimeError, match="reset"):
        ExpertPolicy().act(None)


def test_expert_succeeds_on_open_and_keeps_connectivity():
    info, lams, _, lam_min, policy = run_expert("gcm_env/Open-v0", 0)
    assert info["termination_cause"] == "success"
    assert lams.min() >= lam_min
    assert policy.plans == 1


def test_same_seed_same_episode():
    cheap = ExpertConfig(
        pipeline=PipelineConfig(time_limit=None, max_iterations=20_000, neb_iters=2)
    )
    a = run_expert("gcm_env/Open-v1", 3, cheap, start_noise=0.1)[2]
    b = run_expert("gcm_env/Open-v1", 3, cheap, start_noise=0.1)[2]
    np.testing.assert_array_equal(a, b)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["gcm_env/Academic-v0", "gcm_env/PlanarAcademicDiffDrive-v0"])
def test_expert_succeeds_on_academic_3d_and_diff_drive(env_id):
    info, lams, _, lam_min, _ = run_expert(env_id, 0, max_episode_steps=5000)
    assert info["termination_cause"] == "success", info["termination_cause"]
    assert lams.min() >= lam_min


def test_expert_on_gcm_v1_with_a_scenario_file_of_another_fleet_size(tmp_path):
    from gcm_env.generate import generate_forest
    from gcm_env.scenario import save_scenario

    path = tmp_path / "two.yaml"
    save_scenario(generate_forest(7, size=(12.0, 12.0, 4.0), n_robots=2), path)
    info, lams, _, lam_min, _ = run_expert("gcm_env/GCM-v1", 1, scenario=str(path))
    assert info["termination_cause"] == "success"
    assert lams.min() >= lam_min


CHEAP = PipelineConfig(time_limit=None, max_iterations=20_000, neb_iters=2, shortcut_iters=50)
SHARED = ExpertConfig(
    pipeline=CHEAP, reference="shared", clock="progress", replan_error=0.5, reference_seed=7
)


def test_a_shared_reference_is_planned_once_and_tracked_from_other_starts():
    first = run_expert("gcm_env/Open-v1", 1, SHARED, start_noise=0.1)
    second = run_expert("gcm_env/Open-v1", 2, SHARED, start_noise=0.1)
    for info, lams, _, lam_min, _ in (first, second):
        assert info["termination_cause"] == "success"
        assert lams.min() >= lam_min
    assert first[4].plans == second[4].plans == 0  # the reference is not an episode's plan
    assert second[4].planning_s == 0.0  # ... and it was planned once, in the first episode
    assert second[4].trajectory is first[4].trajectory
    assert not np.array_equal(first[2][:5], second[2][:5])  # other starts, other actions


def test_the_progress_clock_makes_the_action_a_function_of_the_state():
    for clock, same in (("progress", True), ("time", False)):
        env = gym.make("gcm_env/Open-v1", start_noise=0.1)
        policy = ExpertPolicy(replace(SHARED, clock=clock))
        obs, _ = env.reset(seed=3)
        policy.reset(env, 3)
        for _ in range(20):  # under way: the reference velocity changes from step to step
            obs = env.step(policy.act(obs))[0]
        a, b = policy.act(obs), policy.act(obs)  # twice in the same state
        assert np.array_equal(a, b) == same, clock


def test_act_without_replanning_steers_back_and_never_plans():
    env = gym.make("gcm_env/Open-v1")
    policy = ExpertPolicy(replace(SHARED, replan_error=0.01))
    obs, _ = env.reset(seed=0)
    policy.reset(env, 0)
    sim = env.unwrapped.sim
    for _ in range(5):
        obs = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[0]
    moved = sim.state.q.copy()
    start = policy.trajectory.at(0.0)
    sim.state.q[:, :3] += 0.3  # a learner strayed (0.3 m on every axis)
    label = policy.act(obs, replan=False).reshape(sim.n_robots, -1)
    assert policy.plans == 0
    toward = (start[:, :3] - sim.state.q[:, :3]) * label[:, :3]
    assert np.all(toward.sum(axis=1) > 0)  # every robot is sent back toward the path
    sim.state.q[:] = moved


def test_settings_from_the_command_line_and_from_metadata():
    cfg = ExpertConfig().with_overrides({"reference": "shared", "k_p": 3, "max_plans": 2})
    assert (cfg.reference, cfg.k_p, cfg.max_plans) == ("shared", 3.0, 2)
    with pytest.raises(ValueError, match="'nope'"):
        ExpertConfig().with_overrides({"nope": 1})
    with pytest.raises(ValueError, match="max_plans=1.5"):
        ExpertConfig().with_overrides({"max_plans": 1.5})
    with pytest.raises(ValueError, match="clock"):
        ExpertConfig().with_overrides({"clock": "sundial"})
    back = ExpertConfig.from_dict(SHARED.to_dict())
    assert back.to_dict() == SHARED.to_dict()
