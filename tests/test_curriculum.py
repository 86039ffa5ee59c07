"""The start curriculum: a bank of valid starts along a reference path, nearer the goal first,
a difficulty knob, seeded draws, plan files, bad input; honoured by every env."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import gcm_env
from gcm_env.envs.curriculum import StartCurriculum
from gcm_env.envs.vector_env import GCMVectorEnv
from gcm_env.scenario import load_scenario
from gcm_env.world import World


def _world(name="academic"):
    env = gym.make(f"gcm_env/{name.capitalize()}-v1")
    return env.unwrapped.sim.world


def test_bank_holds_only_valid_starts_and_the_scenario_start():
    world = _world()
    starts, fracs = StartCurriculum(n_starts=40).bank(world.scenario, world.is_admissible)
    np.testing.assert_array_equal(starts[0], world.scenario.start)
    assert fracs[0] == 0.0 and fracs.max() < 1.0
    assert all(world.is_admissible(q) for q in starts)
    # the straight line crosses academic's walls: some of the 40 samples were dropped
    assert len(starts) < 40


def test_difficulty_zero_starts_nearest_the_goal_and_one_anywhere():
    world = _world("open")
    s = world.scenario
    cur = StartCurriculum(difficulty=0.0, n_starts=20)
    rng = np.random.default_rng(0)
    goal_d = lambda q: np.linalg.norm(q[:, :3] - s.goal[:, :3], axis=1).mean()  # noqa: E731
    near = {goal_d(cur.draw(s, rng, world.is_admissible)) for _ in range(10)}
    assert len(near) == 1 and near.pop() < 0.1 * goal_d(s.start)
    cur.set_difficulty(1.0)
    spread = [goal_d(cur.draw(s, rng, world.is_admissible)) for _ in range(200)]
    assert min(spread) < 0.1 * goal_d(s.start) and max(spread) == pytest.approx(goal_d(s.start))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        cur.set_difficulty(-0.1)


def test_draws_are_seeded_by_the_env():
    env = gym.make("gcm_env/Academic-v1", curriculum={"difficulty": 1.0})
    a = [env.reset(seed=s)[0] for s in (4, 5, 4)]
    np.testing.assert_array_equal(a[0], a[2])
    distinct = {env.reset(seed=s)[0].tobytes() for s in range(10)}
    assert len(distinct) > 3


def test_reference_from_a_plan_file(tmp_path):
    s = load_scenario("open")
    path = np.linspace(s.start, s.goal, 5)
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"waypoints": path.tolist()}))
    env = gym.make("gcm_env/Open-v1", curriculum={"reference": str(plan), "difficulty": 0.0})
    env.reset(seed=0)
    q = env.unwrapped.sim.state.q
    assert np.linalg.norm(q[:, :3] - s.goal[:, :3], axis=1).mean() < 1.0
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="waypoints"):
        StartCurriculum(str(bad))
    with pytest.raises(ValueError, match="shape"):
        StartCurriculum(np.zeros((1, 4, 4)))
    with pytest.raises(ValueError, match="robots"):
        cur = StartCurriculum(np.zeros((3, 2, 4)))
        cur.bank(s, lambda q: True)
    with pytest.raises(ValueError, match="curriculum"):
        gym.make("gcm_env/Open-v1", curriculum={"difficulti": 0.5})


def test_knob_in_every_env():
    env = gym.make("gcm_env/Open-v1", curriculum={})
    env.unwrapped.set_curriculum_difficulty(0.5)
    assert env.unwrapped.curriculum.difficulty == 0.5
    pz = gcm_env.parallel_env(scenario="open", task_version=1, curriculum={"difficulty": 0.0})
    pz.reset(seed=0)
    q = pz.sim.state.q
    s = pz.sim.scenario
    assert np.linalg.norm(q[:, :3] - s.goal[:, :3], axis=1).mean() < 2.0
    pz.set_curriculum_difficulty(1.0)
    venv = GCMVectorEnv(2, "open", task_version=1, curriculum={"difficulty": 0.0})
    venv.reset(seed=0)
    d = np.linalg.norm(venv.world.measure().q[..., :3] - s.goal[:, :3], axis=-1).mean(-1)
    assert (d < 2.0).all()
    with pytest.raises(ValueError, match="no start curriculum"):
        gym.make("gcm_env/Open-v1").unwrapped.set_curriculum_difficulty(0.5)
    assert isinstance(venv.world, World)


@pytest.mark.parametrize("n_starts", [8, 64, 500])
def test_no_curriculum_start_is_already_at_the_goal(n_starts):
    """Difficulty 0 must not start inside the success radius (a one-step episode that teaches
    nothing; BenchMARL's collector then reset every fleet at every other step)."""
    world = _world()
    s, tol = world.scenario, 0.3
    cur = StartCurriculum(difficulty=0.0, n_starts=n_starts)
    starts, _ = cur.bank(s, world.is_admissible, goal_tolerance=tol)
    gaps = np.linalg.norm(starts[:, :, :3] - s.goal[None, :, :3], axis=-1)
    assert not np.any(np.all(gaps <= tol, axis=1))
    env = GCMVectorEnv(4, scenario="academic", curriculum=cur)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert not terminated.any() and not info["is_success"].any()
