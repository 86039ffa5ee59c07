"""Tests for gcm_env.dynamics.planar: pymunk ground robots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcm_env.dynamics.base import Dynamics
from gcm_env.dynamics.planar import PlanarDynamics, footprints
from gcm_env.scenario import (
    Bounds,
    Box,
    Cylinder,
    PlanarSpec,
    Scenario,
    Sphere,
    load_scenario,
)

PLANAR_SCENARIOS = ["warehouse", "planar_academic"]


def _scenario(start, obstacles=(), bounds=((0, 0, 0), (10, 6, 1))):
    """A planar scenario (height 0.5), built directly (any fleet size, no GCM check)."""
    start = np.array(start, dtype=float)
    return Scenario(
        name="t",
        bounds=Bounds(np.array(bounds[0], float), np.array(bounds[1], float)),
        start=start,
        goal=start,
        obstacles=tuple(obstacles),
        planar=PlanarSpec(0.5),
    )


def _run(dyn, action, steps):
    for _ in range(steps):
        dyn.step(np.asarray(action, dtype=float))


WALL = Box([5.0, 3.0, 0.5], [1.0, 6.0, 1.0])  # face at x = 4.5


def test_protocol_and_shapes():
    dyn = PlanarDynamics(_scenario([[1, 1, 0.5, 0], [1, 3, 0.5, 0]]))
    assert isinstance(dyn, Dynamics)
    assert (dyn.n_robots, dyn.action_dim, dyn.dt) == (2, 3, 0.1)
    assert dyn.q.shape == (2, 4) and dyn.velocity.shape == (2, 3) and dyn.yaw_rate.shape == (2,)
    assert np.all(dyn.q[:, 2] == 0.5)
    assert PlanarDynamics(_scenario([[1, 1, 0.5, 0]]), drive="diff_drive").action_dim == 2


def test_robot_driven_into_wall_stops_at_the_wall():
    dyn = PlanarDynamics(_scenario([[2, 3, 0.5, 0]], [WALL]))
    _run(dyn, [[1, 0, 0]], 60)  # 6 s at up to 1 m/s: would reach x = 7.75 without the wall
    x = dyn.q[0, 0]
    face = 4.5 - dyn.robot_radius
    assert face - 0.01 < x <= face + 2e-3, x
    assert abs(dyn.velocity[0, 0]) < 0.05
    assert dyn.contacts["robot_obstacle"] == 1
    assert dyn.contact_pairs["robot_obstacle"] == [(0, 0)]
    assert dyn.in_contact.tolist() == [True]


def test_fast_robot_does_not_tunnel_through_thin_wall():
    thin = Box([5.0, 3.0, 0.5], [0.05, 6.0, 1.0])
    dyn = PlanarDynamics(_scenario([[2, 3, 0.5, 0]], [thin]), v_max=20.0, a_max=200.0)
    _run(dyn, [[1, 0, 0]], 30)
    assert dyn.q[0, 0] < 5.0 - 0.025 - dyn.robot_radius + 2e-3


def test_bounds_are_walls():
    dyn = PlanarDynamics(_scenario([[1, 1, 0.5, 0]]))
    _run(dyn, [[-1, -1, 0]], 40)
    assert np.all(dyn.q[0, :2] >= dyn.robot_radius - 2e-3)
    assert dyn.contacts["robot_bounds"] == 2  # left and bottom walls
    assert dyn.contact_pairs["robot_bounds"] == [(0, 0), (0, 2)]


def test_robots_collide_with_each_other():
    dyn = PlanarDynamics(_scenario([[3, 3, 0.5, 0], [5, 3, 0.5, 0]]))
    _run(dyn, [[1, 0, 0], [-1, 0, 0]], 30)
    gap = np.linalg.norm(dyn.q[0, :2] - dyn.q[1, :2])
    assert gap >= 2 * dyn.robot_radius - 3e-3
    assert dyn.contacts == {"robot_obstacle": 0, "robot_robot": 1, "robot_bounds": 0}
    assert dyn.contact_pairs["robot_robot"] == [(0, 1)]


def test_no_contacts_in_free_space():
    dyn = PlanarDynamics(_scenario([[3, 3, 0.5, 0]]))
    _run(dyn, [[0.5, 0.2, 0.3]], 5)
    assert sum(dyn.contacts.values()) == 0 and not dyn.in_contact.any()


def test_holonomic_velocity_tracking_with_bounded_acceleration():
    dyn = PlanarDynamics(_scenario([[1, 1, 0.5, 0]]), v_max=1.0, a_max=2.0)
    dyn.step(np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(dyn.velocity[0], [0.2, 0, 0], atol=1e-9)  # a_max * dt
    _run(dyn, [[1, 0, 0]], 9)
    np.testing.assert_allclose(dyn.velocity[0], [1.0, 0, 0], atol=1e-9)
    # 0.5 s accelerating (0.25 m) then 0.5 s at 1 m/s (0.5 m)
    np.testing.assert_allclose(dyn.q[0, :2], [1.75, 1.0], atol=0.02)  # sub-step lag
    _run(dyn, [[-0.5, 0.0, 0.0]], 10)
    np.testing.assert_allclose(dyn.velocity[0], [-0.5, 0, 0], atol=1e-9)


def test_holonomic_speed_capped_and_actions_clipped():
    a = PlanarDynamics(_scenario([[3, 3, 0.5, 0]]), v_max=0.8)
    _run(a, [[1, 1, 0]], 20)
    assert np.linalg.norm(a.velocity[0]) == pytest.approx(0.8, abs=1e-9)
    np.testing.assert_allclose(a.velocity[0, 0], a.velocity[0, 1])
    b = PlanarDynamics(_scenario([[3, 3, 0.5, 0]]), v_max=0.8)
    _run(b, [[7, 7, 0]], 20)  # clipped to [-1, 1]
    np.testing.assert_array_equal(a.q, b.q)


def test_yaw_rate_tracking():
    dyn = PlanarDynamics(_scenario([[3, 3, 0.5, 0]]), yaw_rate_max=1.0, yaw_acc_max=4.0)
    _run(dyn, [[0, 0, 1]], 10)
    assert dyn.yaw_rate[0] == pytest.approx(1.0)
    # 0.25 s ramp (0.125 rad) then 0.75 s at 1 rad/s
    assert dyn.q[0, 3] == pytest.approx(0.875, abs=0.02)
    np.testing.assert_allclose(dyn.q[0, :2], [3, 3], atol=1e-12)  # turning in place
    _run(dyn, [[0, 0, 1]], 40)
    assert -math.pi <= dyn.q[0, 3] < math.pi  # wrapped


def test_yaw_accel_max_is_a_deprecated_alias_of_yaw_acc_max():
    s = _scenario([[3, 3, 0.5, 0]])
    new = PlanarDynamics(s, yaw_acc_max=1.5)
    with pytest.warns(DeprecationWarning, match="yaw_acc_max"):
        old = PlanarDynamics(s, yaw_accel_max=1.5)
    assert old.yaw_acc_max == new.yaw_acc_max == 1.5
    with pytest.warns(DeprecationWarning, match="yaw_acc_max"):
        assert old.yaw_accel_max == 1.5
    _run(new, [[0, 0, 1]], 10)
    _run(old, [[0, 0, 1]], 10)
    np.testing.assert_array_equal(old.q, new.q)
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="yaw_acc_max"):
        PlanarDynamics(s, yaw_accel_max=-1.0)


def test_diff_drive_moves_along_heading():
    dyn = PlanarDynamics(_scenario([[3, 3, 0.5, math.pi / 2]]), drive="diff_drive")
    _run(dyn, [[1, 0]], 20)
    np.testing.assert_allclose(dyn.velocity[0], [0, 1, 0], atol=1e-9)
    assert dyn.q[0, 1] > 4.0 and dyn.q[0, 0] == pytest.approx(3.0, abs=1e-9)
    _run(dyn, [[-1, 0]], 40)  # backwards
    np.testing.assert_allclose(dyn.velocity[0], [0, -1, 0], atol=1e-9)


def test_diff_drive_turns_on_a_circle():
    dyn = PlanarDynamics(
        _scenario([[5, 2, 0.5, 0]], bounds=((0, 0, 0), (10, 10, 1))), drive="diff_drive"
    )
    _run(dyn, [[0.5, 0.5]], 20)
    yaw = dyn.q[0, 3]
    v = dyn.velocity[0, :2]
    lateral = -v[0] * math.sin(yaw) + v[1] * math.cos(yaw)
    assert abs(lateral) < 0.05  # no side slip beyond tracking lag
    assert np.linalg.norm(v) == pytest.approx(0.5, abs=0.05)
    _run(dyn, [[0.5, 0.5]], 200)  # radius v/omega = 1 m around (5, 3)
    assert np.linalg.norm(dyn.q[0, :2] - [5, 3]) == pytest.approx(1.0, abs=0.1)


def test_deterministic_and_reset_replays():
    s = load_scenario("warehouse", check=False)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.2, 1.2, size=(60, s.n_robots, 3))
    a, b = PlanarDynamics(s), PlanarDynamics(s)
    for act in actions:
        a.step(act)
        b.step(act)
    np.testing.assert_array_equal(a.q, b.q)
    first = a.q
    a.reset(s.start)
    np.testing.assert_array_equal(a.velocity, 0.0)
    for act in actions:
        a.step(act)
    np.testing.assert_array_equal(a.q, first)


def test_bad_actions_and_arguments_raise():
    dyn = PlanarDynamics(_scenario([[1, 1, 0.5, 0]]))
    with pytest.raises(ValueError, match="shape"):
        dyn.step(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        dyn.step(np.array([[np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="shape"):
        dyn.reset(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="drive"):
        PlanarDynamics(_scenario([[1, 1, 0.5, 0]]), drive="tank")
    with pytest.raises(ValueError, match="v_max"):
        PlanarDynamics(_scenario([[1, 1, 0.5, 0]]), v_max=0.0)


def test_footprints_cut_obstacles_at_height():
    obs = [
        Box([1, 1, 0.5], [2, 1, 1], math.pi / 2),  # cut: rotated 90 degrees
        Box([1, 1, 2.0], [1, 1, 1]),  # above the plane
        Cylinder([3, 3, 0.5], 0.4, 1.0),
        Cylinder([3, 3, 1.5], 0.4, 0.8),  # 1.1 to 1.9: above
        Sphere([5, 5, 0.8], 0.5),  # cut 0.3 below its centre: r = 0.4
        Sphere([5, 5, 1.5], 0.5),  # does not reach 0.5
    ]
    fp = footprints(obs, 0.5)
    assert [(k, kind) for k, kind, _ in fp] == [(0, "poly"), (2, "circle"), (4, "circle")]
    verts = fp[0][2]
    np.testing.assert_allclose(np.ptp(verts, axis=0), [1, 2], atol=1e-12)  # 90 deg: x/y swap
    np.testing.assert_allclose(fp[1][2], [3, 3, 0.4])
    np.testing.assert_allclose(fp[2][2], [5, 5, 0.4])


def test_sphere_cross_section_blocks_robot():
    ball = Sphere([5, 3, 0.8], 0.5)  # r = 0.4 at z = 0.5
    dyn = PlanarDynamics(_scenario([[3, 3, 0.5, 0]], [ball]))
    _run(dyn, [[1, 0, 0]], 40)
    assert dyn.q[0, 0] == pytest.approx(5 - 0.4 - dyn.robot_radius, abs=0.01)


@pytest.mark.parametrize("name", PLANAR_SCENARIOS)
def test_shipped_planar_scenarios(name):
    s = load_scenario(name)  # validity of start and goal checked by the loader
    assert s.planar is not None
    dyn = PlanarDynamics(s)
    assert dyn.height == s.planar.height
    assert len(dyn.footprint) == len(s.obstacles)  # every obstacle spans the robots' height
    dyn.step(np.zeros((s.n_robots, 3)))
    assert sum(dyn.contacts.values()) == 0
    dyn.reset(s.goal)
    dyn.step(np.zeros((s.n_robots, 3)))
    assert sum(dyn.contacts.values()) == 0
