"""The world: measurements of a fleet among obstacles, single and batched."""

from __future__ import annotations

import numpy as np

from gcm_env.dynamics.kinematic3d import BatchedKinematic3D, Kinematic3D
from gcm_env.scenario import load_scenario
from gcm_env.world import World, default_ray_directions


def _world(name="academic", batch=None):
    s = load_scenario(name)
    dyn = Kinematic3D(s.n_robots) if batch is None else BatchedKinematic3D(batch, s.n_robots)
    return s, World(s, dyn, ray_directions=default_ray_directions(), ray_range=2.0)


def test_ray_directions_are_14_unit_vectors():
    d = default_ray_directions()
    assert d.shape == (14, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert len({tuple(np.round(v, 9)) for v in d}) == 14


def test_rays_see_the_bounds_walls():
    s, w = _world("open")  # 20 x 10 x 4 m, no obstacles
    q = np.array(s.start)
    q[0, :3] = [0.5, 9.0, 3.5]
    st = w.measure(q)
    r = st.rays[0]
    np.testing.assert_allclose(r[:6], [2.0, 0.5, 1.0, 2.0, 0.5, 2.0])  # +x -x +y -y +z -z
    assert np.all(st.rays >= 0) and np.all(st.rays <= 2.0)


def test_rays_see_obstacles():
    s, w = _world("academic")  # wall A: box centred x=4, y in [0, 1], thickness 0.3
    q = np.array(s.start)
    q[0, :3] = [3.0, 0.5, 1.0]
    st = w.measure(q)
    np.testing.assert_allclose(st.rays[0, 0], 4.0 - 0.15 - 3.0, atol=1e-9)


def test_cylinder_flags_and_bounds():
    s, w = _world("open")
    q = np.array(s.start)
    q[1, :3] = q[0, :3] + [0.3, 0.0, 0.0]  # inside robot 0's alpha cylinder
    q[3, :3] = [25.0, 5.0, 2.0]  # outside the 20 m bounds
    st = w.measure(q)
    assert st.in_cylinder.tolist() == [True, True, False, False]
    assert st.in_bounds.tolist() == [True, True, True, False]
    assert st.alpha[0] == 0.0 and st.lambda2 == 0.0
    q[1, :3] = q[0, :3] + [0.3, 0.0, 0.9]  # above the cylinder: fine
    q[3] = s.start[3]
    st = w.measure(q)
    assert not st.in_cylinder.any() and st.in_bounds.all()


def test_offsets_and_clearance():
    s, w = _world("academic")
    st = w.measure(s.start)
    p = s.start[:, :3]
    np.testing.assert_allclose(st.offsets[1, 2], p[2] - p[1])
    np.testing.assert_allclose(st.distances, np.linalg.norm(p[None] - p[:, None], axis=-1))
    np.testing.assert_allclose(st.clearance, w.field.point_distances(p).min(axis=1))


def test_batched_world_equals_single():
    s, w1 = _world("academic")
    _, wb = _world("academic", batch=3)
    rng = np.random.default_rng(0)
    qs = np.array(s.start) + rng.normal(0, 0.2, (3, s.n_robots, 4))
    stb = wb.measure(qs)
    for i in range(3):
        st = w1.measure(qs[i])
        for key in ("lambda2", "cost", "adjacency", "alpha", "clearance", "rays", "offsets"):
            np.testing.assert_allclose(getattr(stb, key)[i], getattr(st, key), atol=1e-12)


def test_is_admissible():
    s, w = _world("academic")
    assert w.is_admissible(s.start)
    q = np.array(s.start)
    q[0, :3] = [4.0, 0.5, 1.0]  # inside wall A
    assert not w.is_admissible(q)


def test_flags_are_the_models_zeros_of_alpha():
    """One definition of the hard requirements: on random configurations (many touching a wall
    or another robot, some on the exact boundaries), a robot is flagged near an obstacle or
    inside another's cylinder exactly where the model's alpha_i is zero, and the configuration is
    valid for the world exactly when the model says so."""
    s, w = _world("academic")
    rng = np.random.default_rng(7)
    p = s.gcm
    q = np.repeat(np.array(s.start)[None], 400, axis=0)
    q[:, :, :3] += rng.normal(scale=0.6, size=(400, 4, 3))
    q[:50, 1, :3] = q[:50, 0, :3] + [p.dxy_min, 0.0, 0.0]  # on the cylinder's side
    q[50:100, 1, :3] = q[50:100, 0, :3] + [0.0, 0.0, p.dz_min]  # on its top
    wall = s.obstacles[0]  # wall A: its -x face at center - size / 2
    face = wall.center[0] - wall.size[0] / 2
    q[100:125, 0, :3] = [face - p.d_m + 1e-9, 0.5, 1.0]  # just within d_m of the face
    q[125:150, 0, :3] = [face - p.d_m, 0.5, 1.0]  # on d_m, up to rounding: either way agrees
    st = w.measure(q)
    flagged = (st.near_obstacle | st.in_cylinder) & st.in_bounds[:, :, None].all(1)
    zero = (st.alpha == 0.0) & st.in_bounds[:, :, None].all(1)
    np.testing.assert_array_equal(flagged, zero)
    assert st.in_cylinder[:100, :2].all() and st.near_obstacle[100:125, 0].all()
    valid = [w.is_admissible(x) for x in q]
    explained = [w.explain_invalid(x) is None for x in q]
    assert valid == explained and 0 < sum(valid) < len(valid)


def test_ring_pattern_sees_a_trunk_at_every_bearing():
    """34 unit rays; a 0.5 m wide vertical trunk 1.2 m away, at any bearing, is hit by one of
    them (the cube pattern misses it at 32 of 72 bearings)."""
    from gcm_env.geometry import ObstacleField
    from gcm_env.scenario import Cylinder
    from gcm_env.world import ring_ray_directions

    d = ring_ray_directions()
    assert d.shape == (34, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.count_nonzero(np.abs(d[:, 2]) < 1e-12) == 16
    misses = {"ring": 0, "cube": 0}
    for bearing in np.linspace(0, 2 * np.pi, 73)[:-1]:
        c = np.array([1.2 * np.cos(bearing), 1.2 * np.sin(bearing), 0.0])
        field = ObstacleField((Cylinder(center=c, radius=0.25, height=4.0),))
        for name, dirs in (("ring", d), ("cube", default_ray_directions())):
            hits = field.ray_distances(np.zeros(3), dirs, 2.0)
            misses[name] += bool(hits.min() >= 2.0)
    assert misses["ring"] == 0 and misses["cube"] >= 24  # 32 of 72 bearings


def test_ray_pattern_option_sets_every_adapters_observation():
    import gymnasium as gym
    import pytest

    import gcm_env  # noqa: F401
    from gcm_env.envs.parallel_env import parallel_env
    from gcm_env.envs.vector_env import GCMVectorEnv
    from gcm_env.world import WorldConfig

    ring = {"rays": "ring"}
    single = gym.make("gcm_env/Academic-v1", world_config=ring)
    obs, _ = single.reset(seed=0)
    task = single.unwrapped.sim.task
    n = task.n_robots
    assert task.n_rays == 34 and obs.shape == (129 + 20 * n,) == single.observation_space.shape
    vec = GCMVectorEnv(2, world_config=ring, task_version=1, max_episode_steps=1000)
    np.testing.assert_array_equal(vec.reset(seed=0)[0][0], obs)
    per, _ = parallel_env(scenario="academic", world_config=ring, task_version=1).reset(seed=0)
    assert per["robot_0"].shape == (task.agent_obs_dim,) and task.agent_obs_dim == 42 + 20
    with pytest.raises(ValueError, match="WorldConfig.rays"):
        WorldConfig(rays="lidar")


def test_sensor_keys_in_task_config_still_set_the_world():
    """Saved models record task_config={"rays": "ring"}: it builds the world_config env."""
    import gymnasium as gym
    import pytest

    import gcm_env  # noqa: F401
    from gcm_env.envs.vector_env import GCMVectorEnv
    from gcm_env.world import WorldConfig

    new = gym.make("gcm_env/Academic-v1", world_config={"rays": "ring", "ray_range": 3.0})
    with pytest.warns(DeprecationWarning, match="world_config"):
        old = gym.make("gcm_env/Academic-v1", task_config={"rays": "ring", "w_cost": 4.0},
                       world_config={"ray_range": 3.0})  # fmt: skip
    assert old.unwrapped.sim.world_config == WorldConfig(rays="ring", ray_range=3.0)
    assert old.unwrapped.task_config.w_cost == 4.0
    assert old.unwrapped.sim.task.ray_range == 3.0
    np.testing.assert_array_equal(old.reset(seed=3)[0], new.reset(seed=3)[0])
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="both"):
        GCMVectorEnv(2, task_config={"rays": "ring"}, world_config={"rays": "cube"})
    with pytest.raises(ValueError, match="unknown keys"):
        GCMVectorEnv(2, world_config={"rays": "ring", "lidar": True})
