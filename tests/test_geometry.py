"""The compiled distance kernels against fcl (and brute force where fcl itself is approximate)."""

from __future__ import annotations

import numpy as np
import pytest

from gcm_env.geometry import BOX, CYLINDER, SPHERE, ObstacleField
from gcm_env.scenario import Box, Cylinder, Sphere
from tests.conftest import random_obstacles


@pytest.fixture(scope="module")
def field():
    return ObstacleField(random_obstacles(np.random.default_rng(7), n=9))


def test_point_distances_equal_fcl(field):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 5, (400, 3))
    np.testing.assert_allclose(
        field.point_distances(pts), field.point_distances_fcl(pts), atol=1e-6
    )


def test_points_inside_have_zero_distance():
    f = ObstacleField(
        [Box([0, 0, 0], [2, 2, 2], 0.5), Cylinder([5, 0, 0], 1, 2), Sphere([0, 5, 0], 1)]
    )
    d = f.point_distances(np.array([[0.1, 0.2, 0.3], [5.2, 0.3, -0.5], [0.3, 5.2, 0.1]]))
    np.testing.assert_allclose(np.diag(d), 0.0, atol=1e-12)


def _brute_segment(field, a, b, samples=20001):
    t = np.linspace(0.0, 1.0, samples)
    pts = a[None] + t[:, None] * (b - a)[None]
    return field.point_distances(pts).min(axis=0)


def test_segment_distances_equal_fcl_for_boxes_and_spheres(field):
    rng = np.random.default_rng(2)
    a, b = rng.uniform(-1, 5, (300, 3)), rng.uniform(-1, 5, (300, 3))
    ours, ref = field.segment_distances(a, b), field.segment_distances_fcl(a, b)
    exact = field.kind != CYLINDER  # fcl answers these with analytic solvers
    np.testing.assert_allclose(ours[:, exact], ref[:, exact], atol=1e-6)
    # fcl's capsule-cylinder distance goes through GJK, about 1e-4 off; ours is exact (below)
    np.testing.assert_allclose(ours[:, ~exact], ref[:, ~exact], atol=2e-4)
    assert (ours[:, ~exact] <= ref[:, ~exact] + 1e-9).all()  # GJK stops early: overestimates


def test_segment_distances_equal_brute_force(field):
    rng = np.random.default_rng(3)
    for _ in range(40):
        a, b = rng.uniform(-1, 5, 3), rng.uniform(-1, 5, 3)
        ours = field.segment_distances(a, b)
        brute = _brute_segment(field, a, b)
        # brute force samples the segment: it can only overestimate, by at most |b - a| / samples
        assert (ours <= brute + 1e-9).all()
        np.testing.assert_allclose(ours, brute, atol=np.linalg.norm(b - a) / 20000 + 1e-9)


def test_segment_closest_point_is_consistent(field):
    rng = np.random.default_rng(4)
    a, b = rng.uniform(-1, 5, (100, 3)), rng.uniform(-1, 5, (100, 3))
    d, t, o = field.segment_closest(a, b)
    s = a[:, None] + t[..., None] * (b - a)[:, None]
    np.testing.assert_allclose(np.linalg.norm(s - o, axis=-1), d, atol=1e-9)
    for k in range(field.n_obstacles):  # the obstacle point lies on obstacle k
        np.testing.assert_allclose(field.point_distances(o[:, k])[:, k], 0.0, atol=1e-9)
    assert ((t >= 0) & (t <= 1)).all()


def test_degenerate_segment_is_a_point(field):
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(field.segment_distances(p, p), field.point_distances(p), atol=1e-12)


def test_ray_distances_match_marching(field):
    rng = np.random.default_rng(5)
    origins = rng.uniform(-1, 5, (60, 3))
    dirs = rng.normal(size=(8, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    r = field.ray_distances(origins, dirs, max_range=6.0)
    s = np.linspace(0, 6.0, 6001)
    for m in range(len(origins)):
        pts = origins[m][None, None] + s[None, :, None] * dirs[:, None, :]
        inside = field.point_distances(pts).min(axis=-1) <= 0.0
        first = np.where(inside.any(axis=1), s[np.argmax(inside, axis=1)], 6.0)
        assert (r[m] <= first + 1e-9).all()  # no sample before the reported hit is inside
        hit = r[m] < 6.0
        on_surface = field.point_distances(origins[m] + r[m][:, None] * dirs).min(axis=-1)
        np.testing.assert_allclose(on_surface[hit], 0.0, atol=1e-9)  # the hit is on a solid
        assert (first[~hit] == 6.0).all()


def test_kinds_and_bounding_boxes_contain_the_shapes(field):
    assert set(field.kind) <= {BOX, CYLINDER, SPHERE}
    rng = np.random.default_rng(6)
    pts = rng.uniform(-1, 5, (2000, 3))
    inside = field.point_distances(pts) == 0.0
    for k in range(field.n_obstacles):
        p = pts[inside[:, k]]
        assert ((p >= field.aabb_lo[k] - 1e-12) & (p <= field.aabb_hi[k] + 1e-12)).all()


def test_empty_field():
    f = ObstacleField([])
    assert f.point_distances(np.zeros((5, 3))).shape == (5, 0)
    assert np.isinf(f.min_clearance(np.zeros((5, 3)))).all()
    assert (f.ray_distances(np.zeros((2, 3)), np.eye(3), 4.0) == 4.0).all()


def test_min_clearance_is_the_minimum_distance(field):
    pts = np.random.default_rng(8).uniform(-1, 5, (500, 3))
    np.testing.assert_allclose(field.min_clearance(pts), field.point_distances(pts).min(axis=1))
    assert field.min_clearance(pts.reshape(50, 10, 3)).shape == (50, 10)
