"""The planner expert: limits, the diff-drive path, success and determinism in the envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gcm_env  # noqa: F401 - registers the ids
from baselines.expert import ExpertConfig, ExpertPolicy, env_limits
from baselines.pipeline import PipelineConfig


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
    assert env_limits(dyn).yaw_acc_max == pytest.approx(dyn.yaw_accel_max)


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
