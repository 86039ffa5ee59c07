"""The RL adapters: Gymnasium, PettingZoo and the native vector env, run through the hosts'
own checkers, plus errors, finiteness and vector-vs-single equality."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # human rendering without a display
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gcm_env
import gcm_env.envs.parallel_env as gcm_pz
from gcm_env.envs.gym_env import GCMEnv
from gcm_env.envs.vector_env import GCMVectorEnv

ROOT = Path(__file__).resolve().parent.parent
GCM_IDS = sorted(k for k in gym.registry if k.startswith("gcm_env/"))


def test_every_id_is_registered_by_import():
    assert set(gcm_env.envs.ENV_IDS) <= set(GCM_IDS)
    for name in ("Academic", "Forest", "RandomForest", "PlanarAcademic", "GCM"):
        assert f"gcm_env/{name}-v0" in GCM_IDS


@pytest.mark.parametrize("env_id", GCM_IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # human render opens a (dummy) window
        check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("env_id", GCM_IDS)
def test_random_rollout_obs_finite_and_in_space(env_id):
    env = gym.make(env_id, start_noise=0.1)
    env.action_space.seed(3)
    obs, info = env.reset(seed=3)
    for _ in range(60):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(obs).all() and np.isfinite(reward)
        for key in ("lambda2", "adjacency", "alpha", "min_clearance", "is_success"):
            assert key in info
        assert info["termination_cause"] in gcm_env.task.CAUSES
        if terminated or truncated:
            obs, info = env.reset()
    env.close()


def test_sb3_check_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(gym.make("gcm_env/Academic-v0").unwrapped, warn=True)


def test_gcm_v0_takes_a_path_and_planar_dynamics(tmp_path):
    path = ROOT / "scenarios" / "planar_academic.yaml"
    env = gym.make("gcm_env/GCM-v0", scenario=str(path), dynamics="planar", drive="diff_drive")
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (4 * 2,)
    assert env.unwrapped.scenario.name == "planar_academic"
    obs, *_ = env.step(np.zeros(8, np.float32))
    assert np.isfinite(obs).all()


def test_random_forest_changes_scenario_each_reset_and_is_seeded():
    def layout(e):
        return np.concatenate([o.center for o in e.unwrapped.scenario.obstacles])

    env = gym.make("gcm_env/RandomForest-v0")
    env.reset(seed=5)
    first = layout(env)
    env.reset()
    second = layout(env)
    env.reset(seed=5)
    again = layout(env)
    assert first.shape != second.shape or not np.array_equal(first, second)
    np.testing.assert_array_equal(first, again)
    assert env.observation_space.shape == gym.make("gcm_env/Academic-v0").observation_space.shape


# ----------------------------------------------------------------------------- bad actions


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.full(16, np.nan), "non-finite"),
        (np.full(16, np.inf), "non-finite"),
        (np.zeros(15), "shape"),
        (np.zeros((4, 3)), "shape"),
    ],
)
def test_bad_actions_raise(bad, match):
    env = GCMEnv("academic")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(bad)
    pz = gcm_env.parallel_env()
    pz.reset(seed=0)
    acts = {a: np.zeros(4) for a in pz.agents}
    acts["robot_0"] = bad[:4] if bad.ndim == 1 and bad.size == 16 else bad
    with pytest.raises(ValueError, match=match):
        pz.step(acts)
    venv = GCMVectorEnv(2)
    venv.reset(seed=0)
    batch = np.stack([np.zeros_like(bad), bad]) if bad.ndim == 1 else np.stack([bad, bad])
    with pytest.raises(ValueError, match=match):
        venv.step(batch)


def test_parallel_env_missing_agent_raises():
    pz = gcm_env.parallel_env()
    pz.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        pz.step({"robot_0": np.zeros(4)})


def test_out_of_range_actions_are_clipped():
    a, b = GCMEnv("academic"), GCMEnv("academic")
    a.reset(seed=0)
    b.reset(seed=0)
    oa, ra, *_ = a.step(np.full(16, 7.0))
    ob, rb, *_ = b.step(np.ones(16))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb  # the action penalty sees the clipped command too


# ----------------------------------------------------------------------------- PettingZoo


def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(gcm_env.parallel_env(start_noise=0.05), num_cycles=200)


@pytest.mark.parametrize(
    "env_id",
    sorted(k for k in __import__("pettingzoo").parallel_registry if k.startswith("gcm_env/")),
)
def test_pettingzoo_registry_ids(env_id):
    import pettingzoo
    from pettingzoo.test import parallel_api_test

    env = pettingzoo.make("parallel", env_id)
    assert env.max_cycles == gym.spec(env_id).max_episode_steps
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(env, num_cycles=30)


def test_pettingzoo_aec_api():
    from pettingzoo.test import api_test

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api_test(gcm_env.env(max_cycles=20), num_cycles=20)


def test_pettingzoo_parallel_seed():
    from pettingzoo.test import parallel_seed_test

    parallel_seed_test(lambda: gcm_env.parallel_env(start_noise=0.1), num_cycles=50)


def test_pettingzoo_max_cycles():
    from pettingzoo.test import max_cycles_test

    max_cycles_test(gcm_pz)


def test_pettingzoo_render():
    from pettingzoo.test import render_test

    render_test(lambda render_mode=None: gcm_env.env(render_mode=render_mode))


def test_pettingzoo_state_is_the_centralised_obs():
    pz = gcm_env.parallel_env()
    obs, _ = pz.reset(seed=1)
    single = GCMEnv("academic")
    cobs, _ = single.reset(seed=1)
    np.testing.assert_array_equal(pz.state(), cobs)
    assert pz.state_space.contains(pz.state())
    assert set(obs) == set(pz.possible_agents)
    assert all(pz.observation_space(a).contains(o) for a, o in obs.items())


# ----------------------------------------------------------------------------- vector env


def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec(
        "gcm_env/Academic-v0", num_envs=1024, vectorization_mode="vector_entry_point"
    )
    assert isinstance(envs.unwrapped, GCMVectorEnv)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (1024, envs.single_observation_space.shape[0])
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.shape == (1024,) and np.isfinite(obs).all()
    assert envs.unwrapped.max_episode_steps == gym.spec("gcm_env/Academic-v0").max_episode_steps
    envs.close()


def test_vector_env_equals_single_envs():
    """Sub-env i steps exactly as a GCMEnv reset with seed + i, through autoresets."""
    b, seed, steps = 4, 11, 80
    kw = dict(start_noise=0.15)
    venv = GCMVectorEnv(b, "academic", max_episode_steps=25, **kw)
    singles = [gym.make("gcm_env/Academic-v0", max_episode_steps=25, **kw) for _ in range(b)]
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vobs, np.stack(sobs), atol=1e-6)
    rng = np.random.default_rng(0)
    done = np.zeros(b, bool)
    n_done = 0
    for _ in range(steps):
        act = rng.uniform(-1, 1, (b, 16)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for i, env in enumerate(singles):
            if done[i]:  # next-step autoreset
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(act[i])
                assert vinfo["termination_cause"][i] == info["termination_cause"]
                np.testing.assert_allclose(vinfo["lambda2"][i], info["lambda2"], atol=1e-9)
            np.testing.assert_allclose(vobs[i], o, atol=1e-6)
            np.testing.assert_allclose(vrew[i], r, atol=1e-9)
            assert (vterm[i], vtrunc[i]) == (te, tr)
            done[i] = te or tr
            n_done += done[i]
    assert n_done > 0  # the comparison went through at least one autoreset


def test_vector_env_rejects_unknown_dynamics():
    with pytest.raises(ValueError, match="unknown dynamics"):
        GCMVectorEnv(2, "planar_academic", dynamics="wheels")
    with pytest.raises(ValueError, match="planar"):
        GCMVectorEnv(2, "academic", drive="diff_drive")


@pytest.mark.parametrize(
    "env_id", ["gcm_env/PlanarAcademicDiffDrive-v1", "gcm_env/PlanarWarehouse-v0"]
)
def test_planar_vector_env_equals_single_envs(env_id):
    """The planar ids' native vector env (one pymunk space per fleet) steps sub-env i exactly as
    the single env reset with seed + i, through autoresets."""
    b, seed, steps = 3, 2, 30
    venv = gym.make_vec(
        env_id, num_envs=b, vectorization_mode="vector_entry_point", max_episode_steps=12,
        start_noise=0.1,
    )  # fmt: skip
    singles = [gym.make(env_id, max_episode_steps=12, start_noise=0.1) for _ in range(b)]
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vobs, np.stack(sobs), atol=1e-6)
    rng = np.random.default_rng(0)
    done = np.zeros(b, bool)
    n_done = 0
    n_act = venv.single_action_space.shape[0]
    for _ in range(steps):
        act = rng.uniform(-1, 1, (b, n_act)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, _ = venv.step(act)
        for i, env in enumerate(singles):
            if done[i]:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(act[i])
            np.testing.assert_allclose(vobs[i], o, atol=1e-6)
            np.testing.assert_allclose(vrew[i], r, atol=1e-9)
            assert (vterm[i], vtrunc[i]) == (te, tr)
            done[i] = te or tr
            n_done += done[i]
    assert n_done > 0  # through at least one autoreset (time limit 12)


# ----------------------------------------------------------------------------- rendering


def test_rgb_array_frame():
    env = gym.make("gcm_env/Academic-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("gcm_env/Academic-v0", render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True)
    env.reset(seed=0)
    for _ in range(15):
        env.step(env.action_space.sample())
    env.close()
    assert list(tmp_path.glob("*.mp4"))


# ----------------------------------------------------------------------------- training


@pytest.mark.slow
def test_sb3_ppo_smoke():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    env = gym.make("gcm_env/Academic-v0", start_noise=0.05)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=0, verbose=0)
    model.learn(total_timesteps=2048)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))


@pytest.mark.slow
def test_train_script_runs(tmp_path):
    pytest.importorskip("stable_baselines3")
    cmd = [
        sys.executable,
        str(ROOT / "train" / "ppo_centralised.py"),
        "--total-timesteps", "256",
        "--num-envs", "2",
        "--n-steps", "64",
        "--batch-size", "64",
        "--n-epochs", "1",
        "--eval-episodes", "1",
        "--net-arch", "16", "16",
        "--out", str(tmp_path / "run"),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "run" / "model.zip").exists()
    assert (tmp_path / "run" / "eval.json").exists()
