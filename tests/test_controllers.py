"""The go-to-goal, gradient and potential-field controllers: actions in range on every dynamics,
the behaviour."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gcm_env  # noqa: F401
from baselines.policies.controllers import (
    CONTROLLERS,
    GoToGoal,
    GradientAscent,
    PotentialField,
    PredictiveDetour,
    PredictiveEscape,
    PredictiveField,
    _detour,
)
from gcm_env.connectivity import GCMModel
from tests.conftest import drive

IDS = ["gcm_env/Academic-v0", "gcm_env/PlanarAcademic-v0", "gcm_env/PlanarAcademicDiffDrive-v0"]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_actions_fit_the_action_space(env_id, name):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    policy = CONTROLLERS[name]()
    policy.reset(env, 0)
    for _ in range(5):
        a = policy.act(obs)
        assert env.action_space.contains(a)
        obs, *_ = env.step(a)


def test_go_to_goal_reaches_the_goal_in_open_space():
    env = gym.make("gcm_env/Open-v0", start_noise=0.05)
    policy = GoToGoal()
    obs, info = env.reset(seed=3)
    policy.reset(env, 3)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
    assert info["termination_cause"] == "success"


def test_gradient_term_raises_lambda2():
    """One small step along the controller's connectivity term increases lambda2."""
    env = gym.make("gcm_env/Open-v0")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    model = GCMModel.from_scenario(sim.scenario)
    q = sim.state.q.copy()
    q[:, :3] += np.array([[-0.2, -0.2, 0], [-0.2, 0.2, 0], [0.2, -0.2, 0], [0.2, 0.2, 0]])
    lam, grad = model.gradient(q)
    assert np.linalg.norm(grad) > 0
    q2 = q.copy()
    q2[:, :3] += 0.01 * grad / np.linalg.norm(grad)
    assert float(model.evaluate(q2).lambda2) > float(lam)


def test_gradient_keeps_more_connectivity_than_go_to_goal():
    """On Open the fleet's formation changes on the way: the ascent holds lambda2 higher."""
    mins = {}
    for policy in (GoToGoal(), GradientAscent()):
        env = gym.make("gcm_env/Open-v0", start_noise=0.1)
        obs, info = env.reset(seed=4)
        policy.reset(env, 4)
        lams, done = [info["lambda2"]], False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            lams.append(info["lambda2"])
            done = terminated or truncated
        mins[policy.name] = min(lams)
    assert mins["gradient"] > mins["go-to-goal"]


def test_potential_field_crosses_random_forests_where_go_to_goal_crashes():
    """On generated forests (training seeds) the reactive formation controller reaches the goal
    with connectivity where flying straight hits a tree; it is deterministic."""
    env = gym.make("gcm_env/RandomForest-v1", start_noise=0.1)
    results = {}
    for policy in (GoToGoal(), PotentialField(), PotentialField()):
        causes = []
        for seed in (1500000, 1500001, 1500002):
            obs, _ = env.reset(seed=seed)
            policy.reset(env, seed)
            done, steps = False, 0
            while not done:
                obs, _, terminated, truncated, info = env.step(policy.act(obs))
                done, steps = terminated or truncated, steps + 1
            causes.append((info["termination_cause"], steps))
        results.setdefault(policy.name, []).append(causes)
    assert [c for c, _ in results["go-to-goal"][0]].count("obstacle") >= 2
    first, again = results["potential-field"]
    assert first == again
    assert [c for c, _ in first].count("success") >= 2


def test_predictive_field_saves_the_episodes_the_field_loses():
    """Training seeds on which the potential field hits a tree or a robot, or loses
    connectivity: its safety-filtered form succeeds (deterministically)."""
    env = gym.make("gcm_env/RandomForest-v1", start_noise=0.1)
    for seed, field_cause in ((300039, "obstacle"), (300048, "robot_collision")):
        causes = []
        for policy in (PotentialField(), PredictiveField()):
            obs, _ = env.reset(seed=seed)
            policy.reset(env, seed)
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(policy.act(obs))
                done = terminated or truncated
            causes.append(info["termination_cause"])
        assert causes == [field_cause, "success"], seed


@pytest.mark.parametrize("env_id", IDS)
def test_prediction_of_one_step_matches_the_env(env_id):
    """The filter's prediction of one step under a command is the env's own next state
    (exact for kinematic3d; for the planar drives to pymunk's sub-steps)."""
    from baselines.policies.controllers import _predict_configs

    env = gym.make(env_id)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    rng = np.random.default_rng(0)
    for _ in range(3):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        env.step(a)
    a = rng.uniform(-0.5, 0.5, env.action_space.shape).astype(np.float32)
    guess = _predict_configs(sim, a.reshape(1, sim.n_robots, -1).astype(np.float64), 1)[0, 0]
    env.step(a)
    tol = 1e-12 if "Planar" not in env_id else 5e-3  # pymunk: sub-steps, contacts
    np.testing.assert_allclose(guess[:, :2], sim.state.q[:, :2], atol=tol)
    np.testing.assert_allclose(guess[:, 3], sim.state.q[:, 3], atol=2 * tol)


def test_detour_is_a_horizontal_tangent_on_the_side_already_taken():
    away = np.array([1.0, 0.0, 0.0])  # the obstacle lies along -x
    left = _detour(np.array([-1.0, 0.3, 0.2]), away)
    np.testing.assert_allclose(left, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(_detour(np.array([-1.0, -0.3, 0.0]), away), [0.0, -1.0, 0.0])
    np.testing.assert_allclose(_detour(np.array([-1.0, 0.0, 0.0]), away), [0.0, 1.0, 0.0])
    np.testing.assert_allclose(_detour(np.array([0.0, 0.0, -1.0]), np.eye(3)[2]), 0.0)


def _drive_three_robots(policy, seed: int, max_steps: int) -> tuple[str, np.ndarray]:
    """``policy`` drives 3 robots on RandomForest-v1 map ``seed`` (ring sensor) to the episode's
    end: its termination cause and the actions it took."""
    env = gym.make(
        "gcm_env/RandomForest-v1",
        start_noise=0.1,
        task_config={"rays": "ring"},
        generator_kwargs={"n_robots": 3},
        max_episode_steps=max_steps,
    )
    return drive(env, policy, seed)


def test_predictive_detour_passes_the_tree_that_stalls_three_robots():
    """3 robots meet a tree head-on (training seed 0, ring sensor): the predictive field stalls
    in front of it; with the detour the fleet goes round and reaches the goal."""
    causes = [_drive_three_robots(p, 0, 600)[0] for p in (PredictiveField(), PredictiveDetour())]
    assert causes == ["", "success"]


def test_predictive_escape_plans_past_the_trunk_inside_the_triangle():
    """3 robots, training seed 7: the trunk stands inside the fleet's triangle and the detour
    teacher stands still until the time limit; the escape teacher notices the stall, plans
    from there and reaches the goal, the same way on a second run (its planner seed is the
    reset seed's)."""
    escape = PredictiveEscape()
    cause0, _ = _drive_three_robots(PredictiveDetour(), 7, 800)
    cause1, a1 = _drive_three_robots(escape, 7, 800)
    plans1 = escape._plans
    cause2, a2 = _drive_three_robots(PredictiveEscape(), 7, 800)
    assert (cause0, cause1, cause2) == ("", "success", "success")
    assert plans1 >= 1
    np.testing.assert_array_equal(a1, a2)
