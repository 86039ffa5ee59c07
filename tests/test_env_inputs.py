"""Env input checks (issue 16): action dtype, finite limits, reset options, render size, and
Gymnasium's passive checker after a refused first reset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gcm_env  # noqa: F401 - registers the ids
from gcm_env.envs.gym_env import GCMEnv
from gcm_env.envs.parallel_env import GCMParallelEnv
from gcm_env.envs.vector_env import GCMVectorEnv
from gcm_env.render import MAX_RENDER_SIDE, Renderer, check_render_size
from gcm_env.scenario import load_scenario


def one_line(excinfo) -> str:
    msg = str(excinfo.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    "action",
    [
        np.full(16, 0.5 + 0.5j),
        np.full(16, "0.1", dtype=object),
        ["a"] * 16,
        np.full(16, 0.1).astype(np.complex64),
    ],
)
def test_a_complex_or_text_action_is_refused_by_every_adapter(action):
    env = GCMEnv(scenario="academic")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers") as e:
        env.step(action)
    one_line(e)
    vec = GCMVectorEnv(2, scenario="academic")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        vec.step(np.stack([np.asarray(action)] * 2))
    pz = GCMParallelEnv(scenario="academic")
    pz.reset(seed=0)
    acts = {a: np.asarray(action)[:4] for a in pz.agents}
    with pytest.raises(ValueError, match="action of robot_0 must hold real numbers"):
        pz.step(acts)
    env.step(np.zeros(16))  # a real action after the refusal: the env still works


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"yaw_rate_max": float("inf")}, "yaw_rate_max"),
        ({"v_max": 1e300}, "v_max"),
        ({"dt": float("nan")}, "dt"),
        ({"dynamics_kwargs": {"a_max": float("inf")}}, "dynamics_kwargs['a_max']"),
        ({"dynamics_kwargs": {"yaw_acc_max": -1e9}}, "dynamics_kwargs['yaw_acc_max']"),
    ],
)
def test_limits_must_be_finite_and_bounded(kwargs, name):
    for make in (lambda: GCMEnv(**kwargs), lambda: gym.make("gcm_env/Academic-v1", **kwargs)):
        with pytest.raises(ValueError) as e:
            make()
        assert one_line(e).startswith(name)


def test_reset_options_are_a_mapping_of_known_keys():
    env = GCMEnv(scenario="academic")
    with pytest.raises(ValueError, match=r"unknown reset options \['strat'\]; known: \['start'\]"):
        env.reset(seed=0, options={"strat": env.scenario.start})
    for bad in ("start", ["start"], 3):
        with pytest.raises(TypeError, match="reset options must be a dict or None") as e:
            env.reset(seed=0, options=bad)
        one_line(e)
    env.reset(seed=0, options={})
    env.reset(seed=0, options=None)
    pz = GCMParallelEnv(scenario="academic")
    with pytest.raises(ValueError, match=r"unknown reset options \['strat'\]"):
        pz.reset(seed=0, options={"strat": env.scenario.start, "noise": 1})
    with pytest.raises(TypeError, match="reset options must be a dict"):
        pz.reset(seed=0, options="start")
    # PettingZoo's own API test resets with foreign options: those are warned about, not refused
    with pytest.warns(UserWarning, match=r"ignoring unknown reset options \['noise'\]"):
        pz.reset(seed=0, options={"noise": 1})
    vec = GCMVectorEnv(2, scenario="academic")
    with pytest.raises(ValueError, match=r"known: \['reset_mask', 'start'\]"):
        vec.reset(seed=0, options={"mask": np.ones(2, bool)})
    with pytest.raises(TypeError, match="reset options must be a dict"):
        vec.reset(seed=0, options="start")


def test_a_refused_first_reset_leaves_a_made_env_usable():
    """Gymnasium 1.4's PassiveEnvChecker fails the next step after a first reset that raised;
    the ids are registered without it (tests/test_envs.py runs the full check_env)."""
    env = gym.make("gcm_env/Academic-v1")
    q = np.array(env.unwrapped.scenario.start)
    q[1, :3] = q[0, :3]  # two robots at one place: refused
    with pytest.raises(ValueError, match="reset option 'start'"):
        env.reset(seed=0, options={"start": q})
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)


def test_render_size_is_capped_in_one_line():
    s = load_scenario("academic")
    for size in [(100_000, 100_000), (MAX_RENDER_SIDE + 1, 64), (63, 480), (640.5, 480)]:
        with pytest.raises(ValueError, match="render size") as e:
            GCMEnv(render_mode="rgb_array", render_size=size)
        one_line(e)
        with pytest.raises(ValueError, match="render size"):
            Renderer(s, width=size[0], height=size[1])
    with pytest.raises(ValueError, match="render size"):
        gym.make("gcm_env/Academic-v1", render_mode="rgb_array", render_size=(100_000, 100_000))
    assert check_render_size(MAX_RENDER_SIDE, 64.0) == (MAX_RENDER_SIDE, 64)
    frame = GCMEnv(render_mode="rgb_array", render_size=(96, 80))
    frame.reset(seed=0)
    assert frame.render().shape == (80, 96, 3)


def test_a_masked_reset_measures_only_its_rows_and_equals_a_full_measure():
    vec = GCMVectorEnv(4, scenario="academic")
    vec.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs_before, *_, info_before = vec.step(rng.uniform(-1, 1, vec.action_space.shape))
    kept_obs, kept_l2 = obs_before.copy(), np.array(info_before["lambda2"]).copy()
    mask = np.array([False, True, False, True])
    obs, info = vec.reset(seed=[None, 11, None, 13], options={"reset_mask": mask})
    full = vec.world.measure()  # every fleet measured again: the same numbers
    np.testing.assert_array_equal(obs, vec.task.observe(full))
    np.testing.assert_array_equal(info["lambda2"], full.lambda2)
    np.testing.assert_array_equal(obs[~mask], kept_obs[~mask])  # the others kept their state
    np.testing.assert_array_equal(obs_before, kept_obs)  # what step returned is untouched
    np.testing.assert_array_equal(info_before["lambda2"], kept_l2)
