"""Kinematic quadrotor dynamics: limits, integration, batching, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcm_env.dynamics import Dynamics
from gcm_env.dynamics.kinematic3d import BatchedKinematic3D, Kinematic3D


def test_satisfies_the_protocol():
    assert isinstance(Kinematic3D(3), Dynamics)
    d = Kinematic3D(3)
    assert (d.n_robots, d.dt, d.action_dim) == (3, 0.1, 4)


def test_constant_acceleration_then_cruise():
    d = Kinematic3D(1, dt=0.1, v_max=1.0, a_max=1.0)
    d.reset(np.zeros((1, 4)))
    for _ in range(10):  # 1 s at 1 m/s^2 reaches 1 m/s after 0.5 m (trapezoidal rule is exact)
        d.step([[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(d.velocity, [[1.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(d.q[0, :3], [0.5, 0.0, 0.0], atol=1e-12)
    for _ in range(10):
        d.step([[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(d.q[0, :3], [1.5, 0.0, 0.0], atol=1e-12)


def test_speed_and_acceleration_limits_hold():
    rng = np.random.default_rng(0)
    d = Kinematic3D(5, v_max=1.0, a_max=1.0, yaw_rate_max=1.0, yaw_acc_max=2.0)
    d.reset(np.zeros((5, 4)))
    v_prev, w_prev = d.velocity.copy(), d.yaw_rate.copy()
    for _ in range(200):
        d.step(rng.uniform(-1.5, 1.5, (5, 4)))
        assert np.all(np.linalg.norm(d.velocity, axis=1) <= 1.0 + 1e-12)
        assert np.all(np.linalg.norm(d.velocity - v_prev, axis=1) <= 0.1 + 1e-12)
        assert np.all(np.abs(d.yaw_rate) <= 1.0 + 1e-12)
        assert np.all(np.abs(d.yaw_rate - w_prev) <= 0.2 + 1e-12)
        assert np.all((d.q[:, 3] >= -math.pi) & (d.q[:, 3] < math.pi))
        v_prev, w_prev = d.velocity.copy(), d.yaw_rate.copy()


def test_diagonal_command_is_capped_at_v_max():
    d = Kinematic3D(1)
    d.reset(np.zeros((1, 4)))
    for _ in range(40):
        d.step(np.ones((1, 4)))
    np.testing.assert_allclose(np.linalg.norm(d.velocity), 1.0, atol=1e-12)


def test_yaw_wraps():
    d = Kinematic3D(1, yaw_rate_max=2.0, yaw_acc_max=100.0)
    d.reset(np.array([[0.0, 0.0, 0.0, 3.1]]))
    d.step([[0.0, 0.0, 0.0, 1.0]])
    assert -math.pi <= d.q[0, 3] < 0.0


def test_out_of_range_commands_are_clipped():
    a, b = Kinematic3D(2), Kinematic3D(2)
    a.reset(np.zeros((2, 4)))
    b.reset(np.zeros((2, 4)))
    a.step(np.full((2, 4), 9.0))
    b.step(np.ones((2, 4)))
    np.testing.assert_array_equal(a.q, b.q)


def test_batched_equals_single_fleets():
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-1, 1, (3, 4, 4))
    batch = BatchedKinematic3D(3, 4)
    batch.reset(q0)
    singles = [Kinematic3D(4) for _ in range(3)]
    for s, q in zip(singles, q0, strict=True):
        s.reset(q)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 4, 4))
        batch.step(a)
        for i, s in enumerate(singles):
            s.step(a[i])
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(batch.q[i], s.q)
        np.testing.assert_array_equal(batch.velocity[i], s.velocity)


def test_batched_masked_reset():
    b = BatchedKinematic3D(3, 2)
    b.reset(np.zeros((2, 4)))
    b.step(np.ones((3, 2, 4)))
    b.reset(np.full((3, 2, 4), 0.5), mask=np.array([False, True, False]))
    np.testing.assert_array_equal(b.q[1], np.full((2, 4), 0.5))
    np.testing.assert_array_equal(b.velocity[1], 0.0)
    assert np.all(b.velocity[0] > 0)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.full((2, 4), np.nan), "non-finite"),
        (np.array([[0, 0, 0, np.inf], [0, 0, 0, 0]]), "non-finite"),
        (np.zeros((2, 3)), "shape"),
        (np.zeros(8), "shape"),
    ],
)
def test_bad_actions_raise(action, match):
    d = Kinematic3D(2)
    d.reset(np.zeros((2, 4)))
    with pytest.raises(ValueError, match=match):
        d.step(action)


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="dt"):
        Kinematic3D(2, dt=0.0)
    with pytest.raises(ValueError, match="n_robots"):
        Kinematic3D(0)
    with pytest.raises(ValueError, match="q0"):
        Kinematic3D(2).reset(np.zeros((3, 4)))
