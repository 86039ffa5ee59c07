"""TaskConfig.connected_feature: the centralised observation carries the episode's
connectivity flag, which the v1 return depends on, in every adapter."""

import gymnasium
import numpy as np
import pytest

import gcm_env  # noqa: F401  (registers the ids)
from gcm_env.task import TaskConfig

KW = {"task_config": {"connected_feature": True}}


def _split(env) -> np.ndarray:
    """Open-v1 commands that pull robot 0 away from the others (lambda2 dips at step 16)."""
    n = env.unwrapped.scenario.n_robots
    a = np.zeros((n, env.action_space.shape[0] // n), dtype=np.float32)
    a[0, 1], a[1:, 1] = 0.5, -0.5
    return a.reshape(-1)


def test_the_flag_is_the_last_entry_and_the_rest_is_the_plain_observation():
    env, plain = gymnasium.make("gcm_env/Open-v1", **KW), gymnasium.make("gcm_env/Open-v1")
    obs, _ = env.reset(seed=0)
    ref, _ = plain.reset(seed=0)
    assert env.observation_space.shape == (plain.observation_space.shape[0] + 1,)
    assert obs[-1] == 1.0 and np.array_equal(obs[:-1], ref)
    flags, a = [], _split(env)
    for _ in range(40):
        obs, r, term, trunc, info = env.step(a)
        ref, r_ref, *_ = plain.step(a)
        assert np.array_equal(obs[:-1], ref) and r == r_ref
        assert obs in env.observation_space
        flags.append(obs[-1])
        # once lost, it stays lost, while the step's own cost may come back to 0
        assert obs[-1] == float(env.unwrapped._sim.track.connected)
        if term:
            break
    assert flags[0] == 1.0 and flags[-1] == 0.0
    assert sorted(flags, reverse=True) == flags


def test_the_vector_env_and_the_parallel_state_give_the_same_flag():
    vec = gymnasium.make_vec(
        "gcm_env/Open-v1", num_envs=2, vectorization_mode="vector_entry_point", **KW
    )
    single = gymnasium.make("gcm_env/Open-v1", **KW)
    par = gcm_env.parallel_env(scenario="open", task_version=1, max_episode_steps=1000, **KW)
    obs, _ = vec.reset(seed=5)
    one, _ = single.reset(seed=5)
    par.reset(seed=5)
    assert np.array_equal(obs[0], one) and np.array_equal(par.state(), one)
    a = _split(single)
    actions = {
        agent: part for agent, part in zip(par.agents, np.split(a, len(par.agents)), strict=True)
    }
    for _ in range(30):
        obs, *_ = vec.step(np.stack([a, a]))
        one, _, term, _, _ = single.step(a)
        par.step(actions)
        assert np.array_equal(obs[0], one) and np.array_equal(par.state(), one)
        if term:
            break
    assert one[-1] == 0.0


def test_same_step_autoreset_flags_the_fresh_fleet_connected():
    vec = gymnasium.make_vec(
        "gcm_env/Open-v1",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP,
        max_episode_steps=25,
        **KW,
    )
    single = gymnasium.make("gcm_env/Open-v1", **KW)
    vec.reset(seed=0)
    a = _split(single)
    for _ in range(25):
        obs, _, term, trunc, info = vec.step(np.stack([a, a]))
        if (term | trunc).any():
            break
    assert (term | trunc).all()
    assert (info["final_obs"][:, -1] == 0.0).all() and (obs[:, -1] == 1.0).all()


def _reset_sim(kwargs: dict):
    """The simulation of an Open-v1 env made with ``kwargs``, just reset."""
    env = gymnasium.make("gcm_env/Open-v1", **kwargs)
    env.reset(seed=0)
    return env.unwrapped._sim


def test_observe_refuses_to_guess_the_flag():
    sim = _reset_sim(KW)
    with pytest.raises(ValueError, match="connected_feature"):
        sim.task.observe(sim.state)
    with pytest.raises(ValueError, match="connected_feature must be true or false"):
        TaskConfig(connected_feature="yes")


AGENT_KW = {"task_config": {"agent_connected_feature": True}}


def _without_flag(rows: np.ndarray, col: int) -> np.ndarray:
    return np.delete(rows, col, axis=-1)


def test_the_agent_flag_is_the_last_own_feature_in_every_robot_row():
    kw = dict(scenario="open", task_version=1, max_episode_steps=1000)
    par, plain = gcm_env.parallel_env(**kw, **AGENT_KW), gcm_env.parallel_env(**kw)
    obs, _ = par.reset(seed=3)
    ref, _ = plain.reset(seed=3)
    task = par.unwrapped._sim.task
    col = task._connected_col
    names = [name for name, _ in task.agent_obs_layout]
    assert names[names.index("neighbours") - 1] == "connected"
    assert task.agent_obs_dim == plain.unwrapped._sim.task.agent_obs_dim + 1
    a = _split(gymnasium.make("gcm_env/Open-v1"))
    parts = dict(zip(par.agents, np.split(a, len(par.agents)), strict=True))
    flags = []
    for _ in range(40):
        for agent in par.agents:
            assert obs[agent] in par.observation_space(agent)
            assert np.array_equal(_without_flag(obs[agent], col), ref[agent])
            assert obs[agent][col] == float(par.unwrapped._sim.track.connected)
        flags.append(obs[par.agents[0]][col])
        obs, _, term, _, _ = par.step(parts)
        ref, *_ = plain.step(parts)
        if any(term.values()):
            break
    assert flags[0] == 1.0 and flags[-1] == 0.0
    assert sorted(flags, reverse=True) == flags
    # the centralised state is unchanged by the per-robot option
    assert par.state().shape == plain.state().shape


def test_the_torchrl_env_carries_the_agent_flag():
    pytest.importorskip("torchrl")
    env = gcm_env.torchrl_env("gcm_env/Open-v1", 2, **AGENT_KW)
    td = env.reset()
    vec = env.fleets.vec
    col = vec.task._connected_col
    got = td["agents", "observation"].numpy()
    assert (got[..., col] == 1.0).all()
    np.testing.assert_array_equal(got, vec.task.observe_agents(vec._state, vec._track.connected))


def test_the_agent_flag_is_refused_without_the_track_and_with_local_only():
    sim = _reset_sim(AGENT_KW)
    with pytest.raises(ValueError, match="agent_connected_feature"):
        sim.task.observe_agents(sim.state)
    with pytest.raises(ValueError, match="agent_connected_feature is global knowledge"):
        TaskConfig(agent_connected_feature=True, local_only=True)
