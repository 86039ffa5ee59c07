"""The -v1 task: the reward bound on its worst cases, success that needs connectivity at every
step, the constraint cost, the bounds-margin shaping, one definition of the hard requirements,
checked starts and no step after the end, in the single, PettingZoo and vector envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gcm_env
from gcm_env.envs.gym_env import GCMEnv
from gcm_env.envs.registration import ENV_IDS
from gcm_env.envs.vector_env import GCMVectorEnv
from gcm_env.scenario import load_scenario
from gcm_env.task import TaskConfig

H = 1000  # the v1 horizon of Open-v1 / Academic-v1


def _go_to_goal(env, hold=()):
    """Commands (N, 4) toward each robot's goal, full speed far away, slower within 1 m; the
    robots in ``hold`` stay put."""
    sim = env.unwrapped.sim
    off = sim.scenario.goal[:, :3] - sim.state.q[:, :3]
    dist = np.linalg.norm(off, axis=1, keepdims=True)
    a = np.zeros((sim.n_robots, 4))
    a[:, :3] = off / np.maximum(dist, 1.0)
    a[list(hold)] = 0.0
    return a


def _run(env, policy, seed=0, steps=H):
    """(return, last info, steps) of one episode under policy(env, t)."""
    env.reset(seed=seed)
    total = 0.0
    for t in range(steps):
        _, r, term, trunc, info = env.step(policy(env, t))
        total += r
        if term or trunc:
            return total, info, t + 1
    return total, info, steps


def test_v1_ids_registered_for_every_v0_id():
    for env_id in ENV_IDS:
        if env_id.endswith("-v0"):
            assert env_id[:-1] + "1" in ENV_IDS
    spec = gym.spec("gcm_env/Academic-v1")
    assert spec.max_episode_steps == spec.kwargs["horizon"]
    assert (
        gym.spec("gcm_env/Forest-v1").max_episode_steps
        >= 2 * gym.spec("gcm_env/Forest-v0").max_episode_steps
    )


def test_v1_config_satisfies_the_reward_bound_and_v0_does_not():
    assert TaskConfig.v1(1000).reward_bound_holds()
    assert not TaskConfig().reward_bound_holds()
    assert not TaskConfig.v1(1000, success_bonus=20.0).reward_bound_holds()


def test_reward_bound_on_the_worst_cases():
    """Success (even after hovering most of the horizon) beats crashing after maximal progress,
    hovering for the whole time limit and reaching the goal without connectivity; the crash is
    worse than hovering and below zero."""
    env = gym.make("gcm_env/Open-v1")

    def crash(env, t):  # fly to the goal, then robot 3 straight up through the ceiling
        sim = env.unwrapped.sim
        if sim.goal_distance > 0.32 and t < 600:
            return _go_to_goal(env)
        a = np.zeros((4, 4))
        a[3, 2] = 1.0
        return a

    r_crash, info, _ = _run(env, crash)
    assert info["termination_cause"] == "out_of_bounds"
    r_hover, info, n = _run(env, lambda env, t: np.zeros(16))
    assert n == H and info["termination_cause"] == ""  # truncated by the time limit
    r_fast, info, n_fast = _run(env, lambda env, t: _go_to_goal(env))
    assert info["is_success"]
    wait = H - n_fast - 5
    r_late, info, _ = _run(env, lambda env, t: np.zeros(16) if t < wait else _go_to_goal(env))
    assert info["is_success"]
    assert r_crash < 0 and r_crash < r_hover
    assert min(r_fast, r_late) > max(r_crash, r_hover)
    # the bound's margin: progress <= 10, shaping in [-1, 1], living terms >= -5.1
    assert r_late > 50 - 10 - 1 - 5.1 - 10


def test_success_needs_connectivity_at_every_step():
    """A go-to-goal fleet that first spreads beyond the communication range (lambda2 = 0) ends
    at the goal without the bonus; v0 would call it a success."""
    out = {}
    for env_id in ("gcm_env/Open-v1", "gcm_env/Open-v0"):
        env = gym.make(env_id)

        def spread(env, t):
            if t < 12:
                a = np.zeros((4, 4))
                a[[0, 2], 1] = -1.0  # robots 0 and 2 toward -y, 1 and 3 toward +y
                a[[1, 3], 1] = 1.0
                return a
            return _go_to_goal(env)

        env.reset(seed=0)
        costs, ret = [], 0.0
        for t in range(H):
            _, r, term, trunc, info = env.step(spread(env, t))
            costs.append(info["cost"])
            ret += r
            if term or trunc:
                break
        out[env_id] = (info, costs, ret)
    info1, costs1, _ = out["gcm_env/Open-v1"]
    assert info1["termination_cause"] == "goal_without_connectivity" and not info1["is_success"]
    assert set(costs1) == {0.0, 1.0} and 1.0 in costs1  # the Safety-Gymnasium cost
    info0, costs0, _ = out["gcm_env/Open-v0"]
    assert info0["is_success"] and min(costs0) > 1.0  # v0: info["cost"] is the GCM cost


def test_terminate_on_low_lambda2_option():
    env = gym.make("gcm_env/Open-v1", task_config={"terminate_on_low_lambda2": True})
    assert env.unwrapped.task_config.success_bonus == 50.0  # the dict overlays the v1 defaults
    env.reset(seed=0)
    a = np.zeros((4, 4))
    a[[0, 2], 1], a[[1, 3], 1] = -1.0, 1.0
    for _ in range(50):
        _, r, term, _, info = env.step(a)
        if term:
            break
    assert info["termination_cause"] == "low_connectivity" and info["cost"] == 1.0
    assert r < -20


def test_bounds_margin_shapes_before_the_wall():
    """Climbing toward the ceiling costs reward inside the 0.3 m margin, before the violation."""
    env = GCMEnv("open", task_version=1, horizon=H)
    env.reset(seed=0)
    a = np.zeros((4, 4))
    a[:, 2] = 1.0  # up: the ceiling is 2 m above
    rewards, heights = [], []
    for _ in range(40):
        _, r, term, _, info = env.step(a)
        if term:
            break
        rewards.append(r)
        heights.append(env.sim.state.q[:, 2].max())
    assert info["termination_cause"] == "out_of_bounds"
    inside = [r for r, z in zip(rewards, heights, strict=True) if z > 4.0 - 0.3]
    outside = [r for r, z in zip(rewards[1:], heights[1:], strict=True) if z < 4.0 - 0.35]
    assert inside == sorted(inside, reverse=True)  # ever more costly toward the wall
    assert max(inside) < min(outside) and min(inside) < min(outside) - 0.1


def test_alpha_cylinder_boundary_is_one_definition():
    """Two robots exactly dxy_min apart at the same height: the model says invalid, the world
    flags them, the task ends the episode, and the start option refuses that configuration."""
    s = load_scenario("open")
    q = np.array(s.start)
    q[1, :3] = q[0, :3] + [s.gcm.dxy_min, 0.0, 0.0]
    env = GCMEnv("open", task_version=1)
    model = env.sim.world.model
    assert not model.is_valid(q)
    assert model.violations(q)[1][:2].all()
    st = env.sim.world.measure(q)
    assert st.in_cylinder[:2].all()
    with pytest.raises(ValueError, match="alpha cylinder"):
        env.reset(seed=0, options={"start": q})
    env.reset(seed=0)
    env.sim.state = env.sim.world.reset(q)
    env.sim.track = env.sim.task.begin(env.sim.state)
    _, _, term, _, info = env.step(np.zeros(16))
    assert term and info["termination_cause"] == "robot_collision"


def _invalid_starts():
    s = load_scenario("academic")
    zeros = np.zeros((4, 4))
    wall = np.array(s.start)
    wall[0, :3] = [3.7, 0.5, 1.0]  # 0.15 m from a wall
    out = np.array(s.start)
    out[2, 2] = 2.5  # above the 2 m ceiling
    far = np.array(s.start)
    far[3, :3] = [11.5, 4.5, 1.0]  # in bounds and free, but out of everyone's range
    return [
        (zeros, "alpha cylinder"),  # issue 9's all-zeros start: every robot at one point
        (out, "outside the bounds"),
        (wall, "within d_m"),
        (far, "lambda2"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.zeros((3, 4)), "shape"),
    ]


@pytest.mark.parametrize("start, match", _invalid_starts())
def test_invalid_start_raises_naming_the_requirement(start, match):
    env = gym.make("gcm_env/Academic-v1")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options={"start": start})
    pz = gcm_env.parallel_env(scenario="academic", task_version=1)
    with pytest.raises(ValueError, match=match):
        pz.reset(seed=0, options={"start": start})
    venv = GCMVectorEnv(2, "academic", task_version=1)
    with pytest.raises(ValueError, match=match):
        venv.reset(seed=0, options={"start": start})


def test_valid_start_option_is_used_by_every_env():
    q = np.array(load_scenario("academic").start)
    q[:, 0] += 0.3
    env = gym.make("gcm_env/Academic-v1")
    env.reset(seed=0, options={"start": q})
    np.testing.assert_allclose(env.unwrapped.sim.state.q, q)
    venv = GCMVectorEnv(3, "academic", task_version=1)
    venv.reset(seed=0, options={"start": q})
    np.testing.assert_allclose(venv.world.measure().q, np.broadcast_to(q, (3, 4, 4)))


@pytest.mark.parametrize("env_id", ["gcm_env/Academic-v1", "gcm_env/Academic-v0"])
def test_step_after_termination_raises(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    a = np.zeros((4, 4))
    a[:, 2] = -1.0  # down through the floor
    for _ in range(50):
        *_, term, _, _ = env.step(a)
        if term:
            break
    assert term
    with pytest.raises(RuntimeError, match="finished episode"):
        env.step(a)
    env.reset(seed=1)
    env.step(np.zeros(16))  # a reset starts a new episode


def test_vector_env_v1_equals_single_envs_with_curriculum():
    """Sub-env i of the v1 vector env steps as a GCMEnv v1 reset with seed + i, curriculum
    starts and autoresets included."""
    b, seed, steps = 3, 5, 70
    kw = dict(start_noise=0.1, curriculum={"difficulty": 0.6})
    venv = GCMVectorEnv(b, "academic", task_version=1, max_episode_steps=20, **kw)
    singles = [
        gym.make("gcm_env/Academic-v1", max_episode_steps=20, horizon=20, **kw) for _ in range(b)
    ]
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(vobs, np.stack(sobs), atol=1e-6)
    rng = np.random.default_rng(1)
    done = np.zeros(b, bool)
    n_done = 0
    for _ in range(steps):
        act = rng.uniform(-1, 1, (b, 16)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for i, env in enumerate(singles):
            if done[i]:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = env.step(act[i])
                assert vinfo["termination_cause"][i] == info["termination_cause"]
                assert vinfo["cost"][i] == info["cost"]
            np.testing.assert_allclose(vobs[i], o, atol=1e-6)
            np.testing.assert_allclose(vrew[i], r, atol=1e-9)
            assert (vterm[i], vtrunc[i]) == (te, tr)
            done[i] = te or tr
            n_done += done[i]
    assert n_done > 0
