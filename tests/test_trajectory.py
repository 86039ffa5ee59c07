"""Tests of the synchronised time-parameterisation (baselines/planning/trajectory.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.trajectory import Trajectory, TrajectoryLimits, time_parameterise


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


# ----------------------------------------------------------------------------- blended


from baselines.planning.trajectory import BlendedTrajectory, blended_trajectory  # noqa: E402


def _fd_blended(traj, dt: float):
    """Speed, acceleration, yaw rate and yaw acceleration by finite differences of ``at``."""
    ts = np.arange(0.0, traj.duration, dt)
    q = traj.at(ts)
    yaw = np.unwrap(q[..., 3], axis=0)
    v = np.diff(q[..., :3], axis=0) / dt
    a = np.diff(v, axis=0) / dt
    w = np.diff(yaw, axis=0) / dt
    return (
        np.linalg.norm(v, axis=-1),
        np.linalg.norm(a, axis=-1),
        np.abs(w),
        np.abs(np.diff(w, axis=0) / dt),
    )


@pytest.mark.parametrize("limits", [TrajectoryLimits(), TrajectoryLimits(0.5, 2.0, 0.7)])
def test_blended_limits_hold_by_finite_differences(wiggly, limits):
    traj = blended_trajectory(wiggly, limits)
    speed, acc, yaw_rate, yaw_acc = _fd_blended(traj, 1e-3)
    assert speed.max() <= limits.v_max * (1 + 1e-6)
    assert yaw_rate.max() <= limits.yaw_rate_max * (1 + 1e-6)
    # second differences at 1 ms resolve the piecewise-constant s'' up to one switch per step
    assert np.percentile(acc, 99.9) <= limits.a_max * 1.01
    yaw_acc_max = limits.a_max * limits.yaw_rate_max / limits.v_max
    assert np.percentile(yaw_acc, 99.9) <= yaw_acc_max * 1.01
    assert traj.info["blends"] > 0 and traj.info["time_scale"] < 1.05


def test_blended_velocity_is_continuous_and_matches_positions(wiggly):
    traj = blended_trajectory(wiggly, TrajectoryLimits())
    dt = 1e-3
    ts = np.arange(0.0, traj.duration, dt)
    v = traj.velocity(ts)
    # no jump: between samples 1 ms apart the velocity changes by at most a_max * dt
    assert np.abs(np.diff(v[..., :3], axis=0)).max() <= 1.0 * dt * 1.05
    q = traj.at(ts)
    fd = (q[2:, :, :3] - q[:-2, :, :3]) / (2 * dt)
    assert np.allclose(fd, v[1:-1, :, :3], atol=2e-3)
    acc = traj.acceleration(ts)
    fda = (v[2:, :, :3] - v[:-2, :, :3]) / (2 * dt)
    close = np.isclose(fda, acc[1:-1, :, :3], atol=2e-2).all(axis=(1, 2))
    assert close.mean() > 0.99  # away from the (finitely many) acceleration switches
    assert np.allclose(traj.velocity(0.0), 0.0) and np.allclose(traj.velocity(traj.duration), 0)


def test_blended_ends_exactly_and_keeps_the_shape(wiggly):
    traj = blended_trajectory(wiggly, TrajectoryLimits())
    np.testing.assert_allclose(traj.at(0.0), _unique(wiggly)[0], atol=1e-12)
    end = traj.at(traj.duration)
    np.testing.assert_allclose(end[:, :3], wiggly[-1, :, :3], atol=1e-12)
    np.testing.assert_allclose(np.cos(end[:, 3]), np.cos(wiggly[-1, :, 3]), atol=1e-12)
    assert traj.times.shape == (len(traj.waypoints),) and np.all(np.diff(traj.times) > 0)
    t, q = traj.sample(0.1)
    assert t[-1] == pytest.approx(traj.duration) and q.shape == (len(t), 3, 4)
    # and it is much faster than stopping at every corner
    assert traj.duration < time_parameterise(wiggly).duration


def _unique(q):
    keep = np.ones(len(q), dtype=bool)
    keep[1:] = np.any(q[1:] != q[:-1], axis=(1, 2))
    return q[keep]


def test_invalid_blends_fall_back_to_stopping_at_the_corner(wiggly):
    """A checker that refuses everything off the polyline: every bent corner is a stop."""
    calls = []

    def refuse(q):
        calls.append(len(q))
        return np.zeros(len(q), dtype=bool)

    traj = BlendedTrajectory(wiggly, TrajectoryLimits(), refuse, max_halvings=2)
    assert len(calls) == 3  # the first try and two halvings
    assert traj.info["blends"] == 0 and traj.info["stops"] > 0
    # then the fleet passes through every waypoint, at rest at the bent ones
    for k, t in enumerate(traj.times):
        np.testing.assert_allclose(traj.at(t)[:, :3], traj.waypoints[k, :, :3], atol=1e-6)
    stopped = np.linalg.norm(traj.velocity(traj.times)[..., :3], axis=-1).max(-1)
    assert np.sum(stopped < 1e-6) >= traj.info["stops"] + 2
    assert traj.duration == pytest.approx(time_parameterise(wiggly).duration, rel=0.02)


def test_blends_are_checked_and_halved_where_refused(wiggly):
    """Refusing deep corner cuts: the blends shrink until they stay close to the corners."""
    base = blended_trajectory(wiggly, TrajectoryLimits())
    corners = _unique(wiggly)[1:-1, :, :3]

    def near_corner_or_segment(q):
        # valid where no robot is farther than 0.05 m from the polyline's vertex set hull proxy:
        # distance of each robot to its nearest waypoint, or to the straight segments
        p = _unique(wiggly)[..., :3]
        a, b = p[:-1], p[1:]
        d = b - a
        x = q[:, None, :, :3]
        t = np.clip(np.sum((x - a) * d, -1) / np.maximum(np.sum(d * d, -1), 1e-12), 0, 1)
        dist = np.linalg.norm(x - (a + t[..., None] * d), axis=-1).min(axis=1)
        return np.all(dist <= 0.05, axis=-1)

    traj = BlendedTrajectory(wiggly, TrajectoryLimits(), near_corner_or_segment, max_halvings=8)
    assert traj.info["halvings"] > 0
    assert traj.duration > base.duration
    ts = np.linspace(0, traj.duration, 3000)
    assert near_corner_or_segment(traj.at(ts)).all()
    assert corners.shape[0] >= traj.info["blends"]


@pytest.mark.parametrize("n_robots", [2, 5, 12])
def test_blended_any_fleet_size_and_yaw_across_pi(n_robots):
    rng = np.random.default_rng(n_robots)
    q = np.cumsum(rng.normal(0.0, 0.8, (8, n_robots, 4)), axis=0)
    q[..., 3] = _wrap(np.pi - 0.1 + np.arange(8)[:, None] * 0.15 * rng.choice([-1, 1], n_robots))
    lim = TrajectoryLimits(v_max=0.8, a_max=0.6, yaw_rate_max=0.5)
    traj = blended_trajectory(q, lim)
    speed, _, yaw_rate, _ = _fd_blended(traj, 2e-3)
    assert speed.max() <= lim.v_max * (1 + 1e-6)
    assert yaw_rate.max() <= lim.yaw_rate_max * (1 + 1e-6)  # no 2 pi jump when crossing pi
    assert traj.at(traj.duration).shape == (n_robots, 4)


def test_blended_degenerate_inputs():
    one = np.zeros((1, 2, 4))
    traj = blended_trajectory(one)
    assert (
        traj.duration == 0.0 and np.allclose(traj.at(1.0), 0) and np.allclose(traj.velocity(0), 0)
    )
    still = np.zeros((3, 2, 4))
    assert blended_trajectory(still).duration == 0.0
    line = np.zeros((2, 1, 4))
    line[1, 0, 0] = 4.0  # 4 m: accelerate 1 s, cruise 3 s at 1 m/s, brake 1 s
    assert blended_trajectory(line).duration == pytest.approx(5.0, rel=2e-3)
    with pytest.raises(ValueError, match="shape"):
        blended_trajectory(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="blend_fraction"):
        blended_trajectory(line, blend_fraction=0.9)
