"""Tests of the synchronised time-parameterisation (baselines/trajectory.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.trajectory import Trajectory, TrajectoryLimits, time_parameterise


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture(scope="module")
def wiggly() -> np.ndarray:
    """A random 3-robot path with a repeated waypoint and a straight subdivided run."""
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0.0, 0.6, (12, 3, 4)), axis=0)
    q[4] = q[3]  # zero-length segment
    q[8] = 0.5 * (q[7] + q[9])  # a point on a straight run (yaw too)
    return q


def _finite_differences(traj: Trajectory, dt: float):
    ts, q = traj.sample(dt)
    assert np.allclose(np.diff(ts)[:-1], dt)
    pos = q[..., :3]
    v = np.diff(pos, axis=0) / np.diff(ts)[:, None, None]
    a = np.diff(v, axis=0) / (0.5 * (np.diff(ts)[1:] + np.diff(ts)[:-1]))[:, None, None]
    yaw_rate = np.diff(np.unwrap(q[..., 3], axis=0), axis=0) / np.diff(ts)[:, None]
    return np.linalg.norm(v, axis=-1), np.linalg.norm(a, axis=-1), np.abs(yaw_rate)


@pytest.mark.parametrize("limits", [TrajectoryLimits(), TrajectoryLimits(0.5, 2.0, 0.7)])
def test_limits_hold_by_finite_differences(wiggly, limits):
    traj = time_parameterise(wiggly, limits)
    speed, acc, yaw_rate = _finite_differences(traj, 0.005)
    assert speed.max() <= limits.v_max * (1 + 1e-6)
    assert acc.max() <= limits.a_max * (1 + 1e-3)
    assert yaw_rate.max() <= limits.yaw_rate_max * (1 + 1e-6)
    # the analytic velocities agree and respect the limits too
    v = traj.velocity(np.linspace(0.0, traj.duration, 997))
    assert np.linalg.norm(v[..., :3], axis=-1).max() <= limits.v_max * (1 + 1e-9)
    assert np.abs(v[..., 3]).max() <= limits.yaw_rate_max * (1 + 1e-9)
    # some robot reaches the speed limit somewhere (time-optimal on long segments)
    assert speed.max() > 0.5 * limits.v_max


def test_passes_through_the_waypoints_in_order(wiggly):
    traj = time_parameterise(wiggly)
    assert traj.times.shape == (len(wiggly),)
    assert traj.times[0] == 0.0 and traj.duration == traj.times[-1] > 0
    assert np.all(np.diff(traj.times) >= 0)
    assert traj.times[4] == traj.times[3]  # repeated waypoint: no time
    q = traj.at(traj.times)
    np.testing.assert_allclose(q[..., :3], wiggly[..., :3], atol=1e-9)
    np.testing.assert_allclose(_wrap(q[..., 3] - wiggly[..., 3]), 0.0, atol=1e-9)
    # between waypoints k and k+1 every robot is on its segment (synchronised)
    for k in (0, 5, 9):
        t = 0.5 * (traj.times[k] + traj.times[k + 1])
        p = traj.at(t)[:, :3]
        a, b = wiggly[k, :, :3], wiggly[k + 1, :, :3]
        frac = np.sum((p - a) * (b - a), axis=1) / np.sum((b - a) ** 2, axis=1)
        np.testing.assert_allclose(a + frac[:, None] * (b - a), p, atol=1e-9)
        assert np.allclose(frac, frac[0]) and 0 < frac[0] < 1


def test_stops_at_bent_corners_but_not_on_straight_runs(wiggly):
    traj = time_parameterise(wiggly)
    np.testing.assert_allclose(traj.velocity(traj.times[6]), 0.0, atol=1e-9)
    assert np.abs(traj.velocity(traj.times[8])).max() > 0.1
    np.testing.assert_allclose(traj.velocity(0.0), 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.velocity(traj.duration), 0.0, atol=1e-12)


def test_corner_jump_trades_stops_for_time(wiggly):
    exact = time_parameterise(wiggly)
    loose = time_parameterise(wiggly, corner_jump=math.inf)
    assert loose.duration < exact.duration
    assert np.abs(loose.velocity(loose.times[6])).max() > 0.1


def test_straight_path_is_a_trapezoid():
    q = np.zeros((3, 2, 4))
    q[:, :, 0] = np.array([0.0, 2.0, 4.0])[:, None]  # 4 m straight, two equal segments
    q[:, 1, 1] = 1.0
    traj = time_parameterise(q, v_max=1.0, a_max=1.0)
    assert traj.duration == pytest.approx(5.0)  # 1 s up, 3 s cruise, 1 s down
    assert traj.times[1] == pytest.approx(2.5)
    np.testing.assert_allclose(traj.at(0.5)[:, 0], 0.125)
    ts, qs = traj.sample(0.3)
    assert ts[-1] == pytest.approx(traj.duration)
    np.testing.assert_allclose(qs[-1], q[-1], atol=1e-12)


def test_yaw_only_motion_is_rate_limited():
    q = np.zeros((2, 2, 4))
    q[1, :, 3] = [3.0, -3.0]  # shortest arcs: +3 and -3 rad
    traj = time_parameterise(q, yaw_rate_max=0.5)
    _, _, yaw_rate = _finite_differences(traj, 0.01)
    assert yaw_rate.max() <= 0.5 * (1 + 1e-6)
    assert traj.duration >= 3.0 / 0.5


def test_degenerate_and_bad_inputs():
    one = time_parameterise(np.zeros((1, 2, 4)))
    assert one.duration == 0.0 and one.at(3.0).shape == (2, 4)
    still = time_parameterise(np.zeros((4, 2, 4)))
    assert still.duration == 0.0
    with pytest.raises(ValueError, match="shape"):
        time_parameterise(np.zeros((3, 2, 3)))
    with pytest.raises(ValueError, match="v_max"):
        TrajectoryLimits(v_max=0.0)
    with pytest.raises(ValueError, match="dt"):
        one.sample(0.0)
    with pytest.raises(TypeError):
        time_parameterise(np.zeros((2, 2, 4)), TrajectoryLimits(), v_max=2.0)
