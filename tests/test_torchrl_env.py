"""The TorchRL env over the native vector env, or over gymnasium's SyncVectorEnv where an id has
none (gcm_env.torchrl_env, gcm_env.torchrl_adapter)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

import gymnasium as gym  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import gcm_env  # noqa: E402
from gcm_env.torchrl_adapter import GcmTorchEnv  # noqa: E402

ENV_KW = {"max_episode_steps": 6, "horizon": 6, "start_noise": 0.1}


def _actions(steps: int, b: int, n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.rand((steps, b, n, 4), generator=g) * 2 - 1


def _run(env: GcmTorchEnv, actions: torch.Tensor):
    """Step with the given actions, resetting finished fleets as the collectors do."""
    td = env.reset()
    out = []
    for a in actions:
        td["agents", "action"] = a
        step, td = env.step_and_maybe_reset(td)
        out.append(step["next"].clone())
    return torch.stack(out)


def test_specs_pass_torchrl_check_and_have_the_marl_layout():
    env = gcm_env.torchrl_env("gcm_env/Open-v1", 3, seed=0)
    check_env_specs(env)
    assert env.batch_size == torch.Size([3])
    assert env.group_map == {"agents": ["robot_0", "robot_1", "robot_2", "robot_3"]}
    obs = env.observation_spec
    assert obs["agents", "observation"].shape == (3, 4, env.vec.task.agent_obs_dim)
    assert obs["state"].shape == (3, env.vec.task.obs_dim)
    assert env.action_spec["agents", "action"].shape == (3, 4, 4)
    assert env.reward_spec["agents", "reward"].shape == (3, 4, 1)
    for key in ("done", "terminated", "truncated"):
        assert env.done_spec[key].shape == (3, 1)
        assert env.done_spec["agents", key].shape == (3, 4, 1)


@pytest.mark.parametrize("env_id", ["gcm_env/Academic-v1", "gcm_env/RandomForest-v1"])
def test_observation_options_reach_the_torchrl_specs_and_observations(env_id):
    """task_config's observation options (here the lambda2 gradient) widen the per-robot
    observation on both fleet paths (native and sync) and leave the other columns as they are."""
    plain = gcm_env.torchrl_env(env_id, 2, seed=0)
    env = gcm_env.torchrl_env(env_id, 2, seed=0, task_config={"gradient_feature": True})
    check_env_specs(env)
    width = plain.observation_spec["agents", "observation"].shape[-1]
    assert env.observation_spec["agents", "observation"].shape[-1] == width + 3
    action = plain.action_spec.zero()
    for a, b in ((plain.reset(), env.reset()), (plain.step(action), env.step(action.clone()))):
        if "next" in a.keys():
            a, b = a["next"], b["next"]
        x, y = a["agents", "observation"].numpy(), b["agents", "observation"].numpy()
        n = len(env.group_map["agents"])
        col = width - 5 * (n - 1)  # the gradient's three columns sit before the neighbour slots
        np.testing.assert_array_equal(np.delete(y, range(col, col + 3), axis=-1), x)


def test_seeding_is_deterministic():
    acts = _actions(14, 2, 4)
    runs = []
    for _ in range(2):
        env = GcmTorchEnv("gcm_env/Open-v1", 2, **ENV_KW)
        env.set_seed(7)
        runs.append(_run(env, acts))
    assert (runs[0] == runs[1]).all()
    env = GcmTorchEnv("gcm_env/Open-v1", 2, **ENV_KW)
    env.set_seed(8)
    other = _run(env, acts)
    assert not torch.equal(other["agents", "observation"], runs[0]["agents", "observation"])


def test_rollout_matches_the_vector_env_across_episode_ends():
    """Same seed, same actions: the TorchRL env's entries are the vector env's (with the
    vector env's own next-step autoreset standing in for TorchRL's reset of finished fleets)."""
    b, steps = 2, 14
    acts = _actions(steps, b, 4, seed=1)
    env = GcmTorchEnv("gcm_env/Open-v1", b, **ENV_KW)
    env.set_seed(3)
    got = _run(env, acts)
    vec = gym.make_vec(
        "gcm_env/Open-v1", num_envs=b, vectorization_mode="vector_entry_point", **ENV_KW
    )
    vec.reset(seed=3)
    vec.reset()  # set_seed's reset, then the rollout's
    t = 0
    for k in range(steps):
        central, reward, term, trunc, info = vec.step(acts[k].numpy())
        per_robot = vec.task.observe_agents(vec._state)
        row = got[t]
        np.testing.assert_array_equal(row["state"].numpy(), central)
        np.testing.assert_array_equal(row["agents", "observation"].numpy(), per_robot)

        def every_robot(x, n=per_robot.shape[1]):  # a fleet's value, as each robot holds it
            return np.repeat(np.asarray(x)[:, None, None], n, axis=1)

        agents = row["agents"]
        np.testing.assert_allclose(agents["reward"].numpy(), every_robot(reward), rtol=1e-6)
        flags = {"terminated": term, "truncated": trunc, "done": term | trunc}
        for key, value in flags.items():
            np.testing.assert_array_equal(row[key].numpy(), value[:, None])
            np.testing.assert_array_equal(agents[key].numpy(), every_robot(value))
        for key in ("is_success", "cost"):
            expected = every_robot(info[key]).astype(np.float32)
            np.testing.assert_array_equal(agents["info", key].numpy(), expected)
        t += 1
        if (term | trunc).any():
            # The vector env resets on its next step and ignores that action; TorchRL resets at
            # once. Reset the finished fleets the same way and compare from there on.
            vec.reset(options={"reset_mask": term | trunc})
    assert got["truncated"].any(), "the budget must cross an episode end"


def test_bad_sizes_are_refused_and_torch_loads_lazily():
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        GcmTorchEnv("gcm_env/Open-v1", 0)
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        GcmTorchEnv("gcm_env/RandomForest-v1", 0)
    code = "import sys, gcm_env; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_ids_without_a_native_vector_env_run_the_single_envs_episodes():
    """RandomForest (a new map per fleet and reset) runs over SyncVectorEnv: fleet i flies the
    episodes of a single env reset with seed + i, then without a seed, across episode ends."""
    kw = {"max_episode_steps": 5, "horizon": 5, "start_noise": 0.1}
    b, steps = 2, 12
    env = GcmTorchEnv("gcm_env/RandomForest-v1", b, **kw)
    check_env_specs(env)
    env.set_seed(11)
    acts = _actions(steps, b, env.n_agents, seed=2)
    got = _run(env, acts)
    singles = [gym.make("gcm_env/RandomForest-v1", **kw) for _ in range(b)]
    for i, single in enumerate(singles):
        single.reset(seed=11 + i)  # set_seed's reset, then the rollout's
        single.reset()
        for k in range(steps):
            central, reward, term, trunc, _ = single.step(acts[k, i].reshape(-1).numpy())
            sim = single.unwrapped.sim
            row = got[k, i]
            np.testing.assert_array_equal(row["state"].numpy(), central)
            agents = sim.task.observe_agents(sim.state)
            np.testing.assert_array_equal(row["agents", "observation"].numpy(), agents)
            np.testing.assert_allclose(row["agents", "reward"].numpy(), reward, rtol=1e-6)
            assert bool(row["terminated"]) == term and bool(row["truncated"]) == trunc
            if term or trunc:
                single.reset()
    assert got["truncated"].sum() >= 2, "the budget must cross an episode end per fleet"


def test_a_fleet_that_changes_size_is_refused():
    """The specs fix N, and the single env refuses a generator whose fleet size changes."""
    env = GcmTorchEnv("gcm_env/RandomForest-v1", 2, generator_kwargs={"n_robots": 3})
    env.reset()
    other = gym.make("gcm_env/RandomForest-v1", generator_kwargs={"n_robots": 5})
    other.reset(seed=0)
    env.fleets.envs[1]._sim = other.unwrapped.sim  # as a generator drawing another size would
    with pytest.raises(ValueError, match="the generator made 3 robots, the env has 5"):
        env.reset()


def test_a_partial_reset_redraws_only_the_masked_fleets_from_their_own_generators():
    env = GcmTorchEnv("gcm_env/Open-v1", 2, **ENV_KW)
    env.set_seed(4)
    td = env.reset()
    td["agents", "action"] = torch.full((2, 4, 4), 0.5)
    _, td = env.step_and_maybe_reset(td)
    before = td["agents", "observation"].clone()
    td.set("_reset", torch.tensor([[True], [False]]))  # as the collectors pass it
    out = env.reset(td)
    obs = out["agents", "observation"]
    assert torch.equal(obs[1], before[1])  # fleet 1 untouched
    single = gym.make("gcm_env/Open-v1", **ENV_KW)
    single.reset(seed=4)  # set_seed's reset, then the rollout's and the partial one
    single.reset()
    single.reset()
    sim = single.unwrapped.sim
    np.testing.assert_array_equal(obs[0].numpy(), sim.task.observe_agents(sim.state))
    assert not out["done"].any() and not out["agents", "done"].any()
