"""FleetSpace: metric, interpolation, steering, discretisation (baselines/planning/space.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.space import FleetSpace, wrap_angle
from gcm_env.scenario import load_scenario


@pytest.fixture
def space() -> FleetSpace:
    return FleetSpace(3, [0, 0, 0], [10, 5, 2], yaw_weight=0.1)


def rand_q(rng, n=3, batch=()):
    q = np.empty(batch + (n, 4))
    q[..., :3] = rng.uniform([0, 0, 0], [10, 5, 2], size=batch + (n, 3))
    q[..., 3] = rng.uniform(-math.pi, math.pi, size=batch + (n,))
    return q


def test_wrap_angle_range():
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))


def test_distance_is_a_metric_with_wrapped_yaw(space):
    rng = np.random.default_rng(0)
    a, b, c = rand_q(rng), rand_q(rng), rand_q(rng)
    assert space.distance(a, a) == pytest.approx(0.0)
    assert space.distance(a, b) == pytest.approx(space.distance(b, a))
    assert space.distance(a, c) <= space.distance(a, b) + space.distance(b, c) + 1e-12
    # positions only: plain Euclidean over all 3N coordinates
    b2 = a.copy()
    b2[:, :3] += 1.0
    assert space.distance(a, b2) == pytest.approx(math.sqrt(9.0))
    # yaw across the +-pi seam is a small difference, weighted by yaw_weight (m/rad)
    y1, y2 = a.copy(), a.copy()
    y1[0, 3], y2[0, 3] = math.pi - 0.05, -math.pi + 0.05
    assert space.distance(y1, y2) == pytest.approx(0.1 * 0.1)


def test_batched_distance_matches_rows(space):
    rng = np.random.default_rng(1)
    a, b = rand_q(rng, batch=(7,)), rand_q(rng, batch=(7,))
    d = space.distance(a, b)
    assert d.shape == (7,)
    assert np.allclose(d, [space.distance(a[k], b[k]) for k in range(7)])


def test_interpolate_ends_and_shortest_yaw(space):
    rng = np.random.default_rng(2)
    a, b = rand_q(rng), rand_q(rng)
    a[0, 3], b[0, 3] = math.radians(170), math.radians(-170)
    qs = space.interpolate(a, b, np.linspace(0, 1, 11))
    assert qs.shape == (11, 3, 4)
    assert np.allclose(qs[0, :, :3], a[:, :3]) and np.array_equal(qs[-1, :, :3], b[:, :3])
    assert np.allclose(np.cos(qs[-1, :, 3]), np.cos(b[:, 3]))
    # robot 0 turns 20 degrees through 180, not 340 degrees through 0
    mid = qs[5, 0, 3]
    assert abs(abs(mid) - math.pi) < 1e-9
    steps = np.abs(wrap_angle(np.diff(qs[:, 0, 3])))
    assert np.allclose(steps, math.radians(2))
    # scalar t gives one configuration
    assert space.interpolate(a, b, 0.5).shape == (3, 4)


def test_steer_respects_delta(space):
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = rand_q(rng), rand_q(rng)
        q, reached = space.steer(a, b, 0.5)
        assert float(space.max_motion(a, q)) <= 0.5 + 1e-9
        if reached:
            assert np.array_equal(q[:, :3], b[:, :3])
        else:
            assert float(space.max_motion(a, q)) == pytest.approx(0.5)
            # on the straight local path toward b
            t = np.linalg.norm(q[:, :3] - a[:, :3]) / np.linalg.norm(b[:, :3] - a[:, :3])
            assert np.allclose(q[:, :3], a[:, :3] + t * (b[:, :3] - a[:, :3]))
    near = a.copy()
    near[:, :3] += 0.1
    q, reached = space.steer(a, near, 0.5)
    assert reached and np.array_equal(q, near)
    with pytest.raises(ValueError, match="delta"):
        space.steer(a, b, 0.0)


def test_steer_many_equals_steer(space):
    rng = np.random.default_rng(4)
    a, b = rand_q(rng, batch=(20,)), rand_q(rng, batch=(20,))
    qs, reached = space.steer_many(a, b, 3.0)
    for k in range(20):
        q, r = space.steer(a[k], b[k], 3.0)
        assert r == reached[k]
        assert np.allclose(q, qs[k])
    assert reached.any() and not reached.all()


def test_discretise_resolution(space):
    rng = np.random.default_rng(5)
    a, b = rand_q(rng), rand_q(rng)
    qs = space.discretise(a, b, 0.05)
    step = np.linalg.norm(np.diff(qs[:, :, :3], axis=0), axis=-1).max()
    assert step <= 0.05 + 1e-12
    assert len(qs) == space.n_segments(a, b, 0.05) + 1
    assert space.n_segments(a, a, 0.05) == 1


def test_contains_and_shape_checks(space):
    q = np.array([[1, 1, 1, 0], [2, 2, 1, 0], [3, 3, 1, 0]], dtype=float)
    assert space.contains(q)
    q[1, 2] = 2.5
    assert not space.contains(q)
    assert space.contains(np.stack([q, q])).shape == (2,)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 4\)"):
        space.check_shape(np.zeros((4, 4)))


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_robots"):
        FleetSpace(0, [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="below"):
        FleetSpace(2, [0, 0, 0], [1, 0, 1])
    with pytest.raises(ValueError, match="yaw_weight"):
        FleetSpace(2, [0, 0, 0], [1, 1, 1], yaw_weight=-1)
    with pytest.raises(ValueError, match="fixed_height"):
        FleetSpace(2, [0, 0, 0], [1, 1, 1], fixed_height=3.0)


def test_from_scenario_planar_and_3d():
    s = load_scenario("academic")
    sp = FleetSpace.from_scenario(s)
    assert sp.n_robots == 4 and sp.free_axes == 3
    assert np.array_equal(sp.hi, s.bounds.hi)
    p = load_scenario("planar_academic")
    spp = FleetSpace.from_scenario(p)
    assert spp.fixed_height == pytest.approx(0.5) and spp.free_axes == 2


def test_path_length(space):
    path = np.zeros((3, 3, 4))
    path[1, :, 0] = 1.0  # every robot moves 1 m: sqrt(3) in the space of all positions
    path[2, :, 0] = 1.0
    path[2, 0, 1] = 2.0
    assert space.path_length(path) == pytest.approx(math.sqrt(3) + 2.0)
