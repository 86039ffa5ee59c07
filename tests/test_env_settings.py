"""One frozen EnvSettings behind the three adapters; one source of each default."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import gcm_env
from gcm_env.envs.gym_env import GCMEnv
from gcm_env.envs.parallel_env import GCMParallelEnv
from gcm_env.envs.registration import episode_steps
from gcm_env.envs.settings import EnvSettings
from gcm_env.envs.vector_env import GCMVectorEnv
from gcm_env.task import CAUSES, NEIGHBOUR_SLOT, VIOLATION_CAUSES, TaskConfig, is_violation
from gcm_env.world import WorldConfig

KW = dict(scenario="open", task_version=1, start_noise=0.05, world_config={"ray_range": 3.0})


def test_keywords_build_the_settings_each_adapter_keeps():
    single = GCMEnv(**KW)
    per = GCMParallelEnv(**KW, max_cycles=500)
    vec = GCMVectorEnv(2, **KW, max_episode_steps=500)
    for env in (single, per, vec):
        s = env.settings
        assert isinstance(s, EnvSettings) and s.scenario == "open" and s.start_noise == 0.05
        assert s.world_config == WorldConfig(ray_range=3.0)
    assert single.settings.task_config.horizon == episode_steps(1)  # no length of its own
    assert per.settings.task_config.horizon == per.max_cycles == 500
    assert vec.settings.task_config.horizon == vec.max_episode_steps == 500
    with pytest.raises(dataclasses.FrozenInstanceError):
        single.settings.dt = 0.2


def test_an_env_built_from_settings_equals_the_keyword_one():
    s = EnvSettings(**KW)
    a, b = GCMEnv(**KW), GCMEnv(settings=s)
    assert b.settings is s
    np.testing.assert_array_equal(a.reset(seed=4)[0], b.reset(seed=4)[0])
    act = np.full(16, 0.3)
    np.testing.assert_array_equal(a.step(act)[0], b.step(act)[0])
    vec = GCMVectorEnv(1, settings=dataclasses.replace(s, max_episode_steps=10))
    np.testing.assert_array_equal(vec.reset(seed=4)[0][0], GCMEnv(settings=s).reset(seed=4)[0])
    per = GCMParallelEnv(settings=s)
    assert per.max_cycles == episode_steps(1)  # settings without a length: the table's
    with pytest.raises(TypeError, match="not both"):
        GCMEnv(settings=s, dt=0.2)
    with pytest.raises(ValueError, match="gymnasium.make"):
        GCMEnv(settings=dataclasses.replace(s, max_episode_steps=10))
    with pytest.raises(ValueError, match="scenario_generator"):
        GCMVectorEnv(2, scenario_generator="forest")


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"dynamics": "wheels"}, ValueError, "unknown dynamics 'wheels'"),
        ({"drive": "diff_drive"}, ValueError, "applies to dynamics='planar' only"),
        ({"dt": 0.0}, ValueError, "dt must be a finite number .*got 0.0"),
        ({"start_noise": -1.0}, ValueError, "start_noise must be finite and >= 0"),
        ({"task_version": 2}, ValueError, "task_version must be 0 or 1, got 2"),
        ({"dynamics_kwargs": {"dt": 0.2}}, ValueError, r"dynamics_kwargs: \['dt'\]"),
        ({"task_config": {"w_progres": 1.0}}, ValueError, "task_config: unknown keys"),
        ({"world_config": {"rays": "lidar"}}, ValueError, "WorldConfig.rays must be one of"),
        ({"max_episode_steps": 0}, ValueError, "episode length"),
        ({"render_size": "big"}, ValueError, "render_size must be"),
        ({"dtt": 0.1}, TypeError, r"unexpected keyword arguments \['dtt'\]"),
    ],
)
def test_every_adapter_refuses_bad_settings_with_the_same_message(kwargs, error, match):
    for make in (GCMEnv, GCMParallelEnv, lambda **kw: GCMVectorEnv(2, **kw)):
        with pytest.raises(error, match=match):
            make(**kwargs)


def test_episode_length_defaults_come_from_the_table():
    """A bare constructor is the GCM id: its lengths, no contradictory PettingZoo default."""
    for version in (0, 1):
        steps = gym.spec(f"gcm_env/GCM-v{version}").max_episode_steps
        assert episode_steps(version) == steps
        per = gcm_env.parallel_env(task_version=version)
        assert per.max_cycles == steps
        assert per.settings.task_config.horizon == (steps if version else None)
    assert (
        GCMEnv(task_version=1).task_config.horizon == gym.spec("gcm_env/GCM-v1").max_episode_steps
    )
    for env_id in ("gcm_env/Forest-v1", "gcm_env/Open-v0"):
        name, version = env_id[len("gcm_env/") :].split("-v")
        assert episode_steps(int(version), name) == gym.spec(env_id).max_episode_steps
    with pytest.raises(ValueError, match="unknown env name"):
        episode_steps(0, "Nowhere")
    with pytest.raises(TypeError):
        TaskConfig.v1()  # the horizon is the caller's episode length, never a default here


def test_one_definition_of_violations_slot_width_and_wilson():
    from baselines.bench.report import wilson
    from baselines.data.evaluate import summarise, wilson_interval
    from baselines.policies.policy_nets import NEIGHBOUR_SLOT as NET_SLOT
    from gcm_env.stats import wilson_interval as core_wilson

    assert wilson is wilson_interval is core_wilson
    assert NET_SLOT == NEIGHBOUR_SLOT
    assert set(VIOLATION_CAUSES) == set(CAUSES) - {"", "success"}
    assert [c for c in CAUSES if is_violation(c)] == list(VIOLATION_CAUSES)
    row = dict(success=False, steps=1, mean_lambda2=1.0, min_lambda2=1.0, low_lambda2_steps=0)
    row.update(time_to_goal_s=None, compute_s=0.0, **{"return": 0.0})
    rows = [{**row, "cause": c} for c in CAUSES]
    assert set(summarise(rows)["violations_by_cause"]) == set(VIOLATION_CAUSES)
    env = GCMEnv("open")
    n = env.sim.n_robots
    assert dict(env.sim.task.agent_obs_layout)["neighbours"] == NEIGHBOUR_SLOT * (n - 1)
