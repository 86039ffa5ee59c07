"""The task: one test per termination cause, the reward formula, observation bounds."""

from __future__ import annotations

import numpy as np
import pytest

from gcm_env.envs.gym_env import GCMEnv
from gcm_env.scenario import load_scenario
from gcm_env.task import CAUSES, TaskConfig

ZERO = np.zeros(16, dtype=np.float32)


def place(env: GCMEnv, q: np.ndarray) -> None:
    """Put a reset env's fleet at ``q`` at rest, valid or not (the reset option refuses an
    invalid start), and restart the task's episode memory there."""
    sim = env.sim
    sim.state = sim.world.reset(np.asarray(q, dtype=np.float64))
    sim.track = sim.task.begin(sim.state)


def _first_step(scenario: str, q: np.ndarray, **kw):
    env = GCMEnv(scenario, **kw)
    env.reset(seed=0)
    place(env, q)
    return env.step(ZERO)


def _open_start():
    return np.array(load_scenario("open").start)


def test_obstacle_violation_terminates_with_penalty():
    q = np.array(load_scenario("academic").start)
    q[0, :3] = [3.7, 0.5, 1.0]  # 0.15 m from wall A (d_m = 0.25)
    obs, reward, terminated, truncated, info = _first_step("academic", q)
    assert terminated and not truncated
    assert info["termination_cause"] == "obstacle" and not info["is_success"]
    assert info["min_clearance"] == pytest.approx(0.15)
    assert reward == pytest.approx(-info["cost"] / 100.0 - 10.0)


def test_robot_collision_inside_the_alpha_cylinder():
    q = _open_start()
    q[1, :3] = q[0, :3] + [0.3, 0.2, 0.5]  # horizontal 0.36 < 0.5, vertical 0.5 < 0.8
    _, reward, terminated, _, info = _first_step("open", q)
    assert terminated and info["termination_cause"] == "robot_collision"
    assert info["alpha"][0] == 0.0 and info["lambda2"] == 0.0


def test_no_collision_above_the_cylinder():
    q = _open_start()
    q[1, :3] = q[0, :3] + [0.3, 0.0, 0.9]  # vertical 0.9 >= dz_min = 0.8
    _, _, terminated, _, info = _first_step("open", q)
    assert not terminated and info["termination_cause"] == ""


def test_out_of_bounds():
    q = _open_start()
    q[2, :3] = [3.5, 4.0, 4.2]  # above the 4 m ceiling
    _, _, terminated, _, info = _first_step("open", q)
    assert terminated and info["termination_cause"] == "out_of_bounds"


def test_success_with_bonus():
    s = load_scenario("open")
    _, reward, terminated, _, info = _first_step("open", np.array(s.goal))
    assert terminated and info["is_success"] and info["termination_cause"] == "success"
    assert reward == pytest.approx(-info["cost"] / 100.0 + 10.0)


def test_low_lambda2_is_off_by_default_and_on_when_asked():
    q = _open_start()
    q[:, 0] = [2.0, 6.0, 10.0, 14.0]  # 4 m apart: no links, lambda2 = 0, no hard violation
    q[:, 1:3] = [5.0, 2.0]
    _, reward, terminated, _, info = _first_step("open", q)
    assert info["lambda2"] == 0.0 and not terminated
    assert reward == pytest.approx(-1.0)  # cost = c_max
    cfg = TaskConfig(terminate_on_low_lambda2=True)
    _, reward, terminated, _, info = _first_step("open", q, task_config=cfg)
    assert terminated and info["termination_cause"] == "low_connectivity"
    assert reward == pytest.approx(-1.0 - 10.0)


def test_reward_formula_progress_and_action_terms():
    cfg = TaskConfig(w_cost=0.5, w_progress=3.0, w_action=0.2)
    env = GCMEnv("open", task_config=cfg)
    _, info0 = env.reset(seed=0)
    a = np.zeros((4, 4), np.float32)
    a[:, 0] = 1.0  # +x, toward the goals
    a[0, 3] = 0.5
    _, reward, _, _, info = env.step(a)
    progress = info0["goal_distance"] - info["goal_distance"]
    assert progress > 0
    a2 = np.mean(np.sum(a.astype(float) ** 2, axis=1))
    expected = -0.5 * info["cost"] / 100.0 + 3.0 * progress - 0.2 * a2
    assert reward == pytest.approx(expected, rel=1e-9)


def test_task_config_dict_and_strict_keys():
    env = GCMEnv("open", task_config={"goal_tolerance": 0.5})
    assert env.sim.task_config.goal_tolerance == 0.5
    with pytest.raises(ValueError, match="unknown keys"):
        GCMEnv("open", task_config={"w_progres": 1.0})
    with pytest.raises(ValueError, match="goal_tolerance"):
        TaskConfig(goal_tolerance=0.0)


def test_observations_stay_finite_and_bounded_far_out_of_bounds():
    q = _open_start()
    q[3, :3] = [1e6, -1e6, 1e6]
    obs, *_ = _first_step("open", q)
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    assert obs.min() >= -1.0 and obs.max() <= 1.0


def test_observation_layout_lengths():
    env = GCMEnv("academic")
    task = env.sim.task
    assert sum(k for _, k in task.obs_layout) == task.obs_dim == 129
    assert sum(k for _, k in task.agent_obs_layout) == task.agent_obs_dim == 42
    obs, _ = env.reset(seed=0)
    s = env.scenario
    ext = s.bounds.hi - s.bounds.lo
    np.testing.assert_allclose(
        obs[:12], ((s.goal[:, :3] - s.start[:, :3]) / ext).ravel(), atol=1e-6
    )
    lam = obs[task.obs_dim - 7]  # lambda2 / N sits before the 6 adjacency entries
    assert lam == pytest.approx(2.0 / 4, abs=1e-6)


def test_agent_observation_neighbour_mask():
    import gcm_env

    pz = gcm_env.parallel_env(scenario="academic")
    obs, _ = pz.reset(seed=0)
    # start: a 2 x 2 square of side 2; diagonals 2.83 m > D = 2.5 are not neighbours
    o = obs["robot_0"]
    slots = o[-15:].reshape(3, 5)  # robots 1, 2, 3
    np.testing.assert_array_equal(slots[:, 4], [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(slots[2], 0.0)
    np.testing.assert_allclose(slots[0, :3], [0.0, 2.0 / 2.5, 0.0], atol=1e-6)


def test_causes_are_documented_strings():
    assert CAUSES[0] == "" and set(CAUSES[1:]) == {
        "obstacle",
        "robot_collision",
        "out_of_bounds",
        "low_connectivity",
        "success",
        "goal_without_connectivity",
    }
