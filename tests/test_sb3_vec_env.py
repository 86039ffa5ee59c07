"""The SB3 VecEnv over the native vector env: SB3's own checks, equality with DummyVecEnv over
the per-env path on fixed actions (autoresets included), seeding, the curriculum knob, PPO."""

from __future__ import annotations

import dataclasses
import os

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

import gcm_env  # noqa: E402, F401
from gcm_env.envs.sb3_vec_env import GCMSB3VecEnv, make_sb3_vec_env  # noqa: E402
from gcm_env.envs.vector_env import GCMVectorEnv  # noqa: E402


@pytest.mark.parametrize("env_id", ["gcm_env/Academic-v1", "gcm_env/Academic-v0"])
def test_equals_dummy_vec_env_over_single_envs(env_id):
    b, kw = 4, dict(start_noise=0.1, max_episode_steps=30)
    ours = GCMSB3VecEnv(env_id, b, **kw)
    ref = DummyVecEnv([lambda: gym.make(env_id, **kw) for _ in range(b)])
    ours.seed(3)
    ref.seed(3)
    np.testing.assert_allclose(ours.reset(), ref.reset(), atol=1e-6)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(90):
        a = rng.uniform(-1, 1, (b, 16)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, atol=1e-5)
        assert r1.dtype == np.float32 and d1.dtype == np.bool_
        np.testing.assert_array_equal(d1, d2)
        for i in range(b):
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
            assert i1[i]["termination_cause"] == i2[i]["termination_cause"]
            assert i1[i]["cost"] == pytest.approx(i2[i]["cost"])
            if d1[i]:
                n_done += 1
                np.testing.assert_allclose(
                    i1[i]["terminal_observation"], i2[i]["terminal_observation"], atol=1e-6
                )
            else:
                assert "terminal_observation" not in i1[i]
    assert n_done >= b  # every sub-env went through at least one autoreset on average


def test_same_step_autoreset_returns_the_new_episode():
    venv = GCMVectorEnv(2, "academic", task_version=1, autoreset_mode="same_step")
    obs0, _ = venv.reset(seed=0)
    a = np.zeros((2, 4, 4))
    a[0, :, 2] = -1.0  # fleet 0 dives through the floor
    for _ in range(30):
        obs, _, term, _, info = venv.step(a)
        if term[0]:
            break
    assert term[0] and info["_final_obs"][0] and not info["_final_obs"][1]
    np.testing.assert_allclose(obs[0], obs0[0], atol=1e-6)  # back at the (noise-free) start
    assert not np.allclose(info["final_obs"][0], obs0[0])
    assert info["termination_cause"][0] == "out_of_bounds"


def test_attributes_methods_and_curriculum_knob():
    venv = GCMSB3VecEnv("gcm_env/Academic-v1", 2, curriculum={"difficulty": 0.0})
    assert venv.get_attr("max_episode_steps") == [1000, 1000]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    venv.env_method("set_curriculum_difficulty", 1.0)
    assert venv.venv.curriculum.difficulty == 1.0
    venv.set_curriculum_difficulty(0.25)
    assert venv.get_attr("curriculum")[0].difficulty == 0.25
    with pytest.raises(ValueError, match="difficulty"):
        venv.set_curriculum_difficulty(2.0)


def test_ids_without_a_native_vector_env_are_refused():
    with pytest.raises(ValueError, match="no native vector env"):
        GCMSB3VecEnv("gcm_env/RandomForest-v1", 2)
    planar = GCMSB3VecEnv("gcm_env/PlanarAcademic-v1", 2)  # pymunk fleets, batched world
    assert planar.reset().shape == (2, planar.observation_space.shape[0])
    with pytest.raises(ValueError, match="same_step"):
        GCMSB3VecEnv(GCMVectorEnv(2, "academic"))


def test_ppo_trains_on_it():
    """SB3's PPO collects rollouts across autoresets, logs episodes through VecMonitor and
    updates its policy (a few hundred steps)."""
    venv = make_sb3_vec_env("gcm_env/Open-v1", 8, seed=0, max_episode_steps=40)
    assert isinstance(venv, VecMonitor)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=0, verbose=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) > 0  # episodes ended (time limit 40) and were logged
    after = list(model.policy.parameters())
    assert any(not np.allclose(a.detach(), b) for a, b in zip(after, before, strict=True))
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8, 16)


@pytest.mark.parametrize("env_id", ["gcm_env/Forest-v1", "gcm_env/PlanarWarehouse-v1"])
def test_threaded_measurement_is_identical(env_id):
    """Batches of >= 256 robots measure the obstacles on a second thread; nothing changes."""
    b, kw = 70, dict(start_noise=0.1, max_episode_steps=20)  # 280 robots: threads on
    threaded = GCMSB3VecEnv(env_id, b, **kw)
    serial = GCMSB3VecEnv(GCMVectorEnv(b, **_native_kwargs(env_id, kw), threads=False))
    if (os.cpu_count() or 1) > 1:
        assert threaded.venv.world._pool_for(np.zeros((b, 4, 3))) is not None
    assert serial.venv.world._pool_for(np.zeros((b, 4, 3))) is None
    threaded.seed(5)
    serial.seed(5)
    np.testing.assert_array_equal(threaded.reset(), serial.reset())
    rng = np.random.default_rng(1)
    shape = (b,) + threaded.action_space.shape
    for _ in range(45):  # autoresets included
        a = rng.uniform(-1, 1, shape).astype(np.float32)
        o1, r1, d1, i1 = threaded.step(a)
        o2, r2, d2, i2 = serial.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert [i["min_clearance"] for i in i1] == [i["min_clearance"] for i in i2]
    q = threaded.venv.world.dynamics.q
    m1, m2 = threaded.venv.world.measure(q), serial.venv.world.measure(q)
    for f in dataclasses.fields(m1):
        a, c = getattr(m1, f.name), getattr(m2, f.name)
        assert (a is None and c is None) or (a.shape == c.shape and np.array_equal(a, c)), f.name


def _native_kwargs(env_id, kw):
    spec = gym.spec(env_id)
    return {
        **spec.kwargs,
        **kw,
        "autoreset_mode": "same_step",
    }
