"""The GCM model: the spec's sanity values, invariances, properties, gradient, reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcm_env.connectivity import GCMModel, cost_from_lambda2, fall, rise
from gcm_env.geometry import ObstacleField
from gcm_env.reference import reference_adjacency
from gcm_env.scenario import Bounds, Box, Cylinder, GCMParams, Sphere
from tests.conftest import random_obstacles

PARAMS = GCMParams()
FREE = GCMModel(PARAMS, ObstacleField([]))


def tetrahedron(side: float = 2.0, offset=(5.0, 5.0, 5.0)) -> np.ndarray:
    a = side
    p = np.array(
        [
            [0, 0, 0],
            [a, 0, 0],
            [a / 2, a * np.sqrt(3) / 2, 0],
            [a / 2, a * np.sqrt(3) / 6, a * np.sqrt(2 / 3)],
        ]
    )
    return p + np.asarray(offset)


def test_ramps():
    assert rise(0.0, 1, 2, 3) == 0 and rise(2.5, 1, 2, 3) == 3
    np.testing.assert_allclose(rise(1.5, 1, 2, 3), 1.5)
    np.testing.assert_allclose(fall(1.5, 1, 2, 3) + rise(1.5, 1, 2, 3), 3)


def test_tetrahedron_sanity_values():
    ev = FREE.evaluate(tetrahedron())
    off = ~np.eye(4, dtype=bool)
    np.testing.assert_allclose(ev.adjacency[off], 1.0, atol=1e-12)
    np.testing.assert_allclose(ev.lambda2, 4.0, atol=1e-12)
    np.testing.assert_allclose(ev.cost, 100 * np.exp(0.2 - 4), atol=1e-12)
    np.testing.assert_allclose(ev.cost, 2.237, atol=1e-3)
    assert ev.valid


def test_robot_near_obstacle_nulls_its_row_and_column():
    q = tetrahedron()
    box = Box(q[0] + [-0.2 - 0.5, 0, 0], [1.0, 1.0, 1.0])  # robot 0 is 0.2 m from its face
    model = GCMModel(PARAMS, ObstacleField([box]))
    ev = model.evaluate(q)
    assert ev.alpha[0] == 0
    assert (ev.adjacency[0] == 0).all() and (ev.adjacency[:, 0] == 0).all()
    assert ev.lambda2 == 0 and ev.cost == PARAMS.c_max and not ev.valid
    assert (ev.adjacency[1:, 1:][~np.eye(3, dtype=bool)] > 0).all()
    assert "robot 0" in model.explain_invalid(q) and "obstacle 0" in model.explain_invalid(q)


def test_alpha_cylinder_is_a_downwash_keep_out():
    q = tetrahedron()
    above = q.copy()
    above[1] = q[0] + [0.3, 0.0, 0.5]  # inside: 0.3 m horizontally, 0.5 m vertically
    ev = FREE.evaluate(above)
    assert ev.alpha[0] == 0 and ev.alpha[1] == 0 and ev.lambda2 == 0
    assert "robots 0 and 1" in FREE.explain_invalid(above)
    side = q.copy()
    side[1] = q[0] + [0.8, 0.0, 0.0]  # same height, apart horizontally: fine
    assert FREE.evaluate(side).alpha[0] == 1.0
    over = q.copy()
    over[1] = q[0] + [0.0, 0.0, 1.1]  # straight above but beyond dz_max: fine
    assert FREE.evaluate(over).alpha[0] == 1.0


def test_line_of_sight_blocked_by_a_wall():
    p = np.array([[0.0, 0, 1], [2.0, 0, 1], [0, 2.0, 1], [2.0, 2.0, 1]])
    wall = Box([1.0, 1.0, 1.0], [0.1, 0.1, 5.0])  # thin pillar on the diagonals only
    wall2 = Box([1.0, -0.0, 1.0], [0.1, 0.1, 5.0])  # on the 0-1 link
    ev = GCMModel(PARAMS, ObstacleField([wall, wall2])).evaluate(p, need_weights=True)
    assert ev.weights["gamma_b"][0, 1] == 0 and ev.adjacency[0, 1] == 0
    assert ev.weights["gamma_b"][0, 3] == 0  # the diagonal through the pillar
    assert ev.weights["gamma_b"][0, 2] == 1.0


def test_cost_function():
    lam = np.array([0.0, 0.19, 0.2, 1.2])
    np.testing.assert_allclose(cost_from_lambda2(lam, PARAMS), [100, 100, 100, 100 * np.exp(-1)])


positions = st.lists(st.tuples(*[st.floats(-3, 3)] * 3), min_size=2, max_size=7)


@settings(max_examples=150, deadline=None)
@given(positions, st.tuples(*[st.floats(-20, 20)] * 3), st.randoms(use_true_random=False))
def test_translation_and_renumbering_invariance(pts, shift, rnd):
    q = np.array(pts)
    lam = FREE.lambda2(q)
    np.testing.assert_allclose(FREE.lambda2(q + np.array(shift)), lam, atol=1e-9)
    perm = list(range(len(q)))
    rnd.shuffle(perm)
    np.testing.assert_allclose(FREE.lambda2(q[perm]), lam, atol=1e-9)


def _n_components(adj: np.ndarray) -> int:
    n, seen, count = len(adj), set(), 0
    for s in range(n):
        if s in seen:
            continue
        count += 1
        stack = [s]
        seen.add(s)
        while stack:
            i = stack.pop()
            for j in np.flatnonzero(adj[i] > 0):
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
    return count


@settings(max_examples=200, deadline=None)
@given(positions)
def test_lambda2_bounds_and_zero_iff_disconnected(pts):
    q = np.array(pts)
    model = GCMModel(PARAMS, ObstacleField([Sphere([0, 0, 0], 0.7), Box([1, 1, 0], [1, 0.2, 3])]))
    ev = model.evaluate(q)
    n = len(q)
    assert 0 <= ev.lambda2 <= n * ev.adjacency.max() + 1e-9
    if _n_components(ev.adjacency) > 1:
        assert ev.lambda2 < 1e-9
    else:  # connected: lambda2 >= w_min * lambda2(unweighted) >= w_min * 4 / (n * diameter)
        w_min = ev.adjacency[ev.adjacency > 0].min()
        assert ev.lambda2 >= 0.99 * w_min * 4 / n**2


def test_batch_shapes_agree_with_single():
    rng = np.random.default_rng(0)
    model = GCMModel(PARAMS, ObstacleField(random_obstacles(rng)), Bounds([0, 0, 0], [4, 4, 4]))
    q = rng.uniform(0, 4, (2, 3, 5, 4))
    ev = model.evaluate(q)
    assert ev.lambda2.shape == (2, 3) and ev.adjacency.shape == (2, 3, 5, 5)
    for idx in np.ndindex(2, 3):
        one = model.evaluate(q[idx])
        np.testing.assert_allclose(ev.lambda2[idx], one.lambda2)
        np.testing.assert_allclose(ev.adjacency[idx], one.adjacency)
    cost, valid = model.cost_and_validity(q)
    np.testing.assert_allclose(cost, ev.cost)
    np.testing.assert_array_equal(valid, ev.valid)
    np.testing.assert_allclose(model.cost(q), ev.cost)


def test_bad_shapes_and_nan_are_rejected():
    with pytest.raises(ValueError, match="shape"):
        FREE.evaluate(np.zeros((4, 5)))
    with pytest.raises(ValueError, match="NaN"):
        FREE.evaluate(np.full((4, 3), np.nan))


def test_out_of_bounds_is_invalid():
    model = GCMModel(PARAMS, ObstacleField([]), Bounds([0, 0, 0], [10, 10, 10]))
    q = tetrahedron(offset=(8.5, 5, 5))
    assert not model.evaluate(q).valid
    assert "outside the bounds" in model.explain_invalid(q)
    assert model.explain_invalid(tetrahedron()) is None


def test_compiled_model_equals_the_reference():
    rng = np.random.default_rng(11)
    obstacles = random_obstacles(rng, n=8)
    field = ObstacleField(obstacles)
    model = GCMModel(PARAMS, field)
    checked = 0
    for _ in range(60):
        q = tetrahedron(offset=rng.uniform(0, 3, 3)) + rng.normal(0, 0.3, (4, 3))
        ev = model.evaluate(q, need_weights=True)
        ref = reference_adjacency(q, PARAMS, field)
        for name in ("gamma_a", "beta", "alpha_r", "alpha_e"):
            np.testing.assert_allclose(ev.weights[name], ref[name], atol=1e-9, err_msg=name)
        # gamma_b: fcl's capsule-cylinder distance is 1e-4 off (GJK); slope of gamma_b <= 2*pi
        np.testing.assert_allclose(ev.weights["gamma_b"], ref["gamma_b"], atol=2e-3)
        np.testing.assert_allclose(ev.lambda2, ref["lambda2"], atol=5e-3)
        checked += ev.lambda2 > 0
    assert checked > 10


def _finite_difference(model, q, h=1e-6):
    g = np.zeros_like(q)
    for i in range(q.shape[0]):
        for c in range(3):
            qp, qm = q.copy(), q.copy()
            qp[i, c] += h
            qm[i, c] -= h
            g[i, c] = (model.lambda2(qp) - model.lambda2(qm)) / (2 * h)
    return g


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    obstacles = [
        Box([1.0, 1.0, 1.0], [0.6, 0.3, 2.0], 0.4),
        Cylinder([1.0, -0.4, 1.0], 0.25, 2.0),
        Sphere([1.0, 2.4, 1.6], 0.3),
    ]
    model = GCMModel(PARAMS, ObstacleField(obstacles))
    base = np.array([[0.0, 0, 1], [2.0, 0, 1.2], [0.2, 2.0, 0.9], [2.2, 2.1, 1.5], [1.0, 3.2, 0.4]])
    tested = 0
    for _ in range(400):
        q = base + rng.normal(0, 0.35, base.shape)
        lam, grad = model.gradient(q)
        vals = np.linalg.eigvalsh(
            np.diag(model.evaluate(q).adjacency.sum(1)) - model.evaluate(q).adjacency
        )
        if lam < 1e-3 or vals[2] - vals[1] < 1e-3:
            continue  # lambda2 not simple or zero: no gradient to check
        fd = _finite_difference(model, q)
        np.testing.assert_allclose(grad, fd, atol=1e-5 * (1 + np.abs(fd).max()))
        tested += 1
        if tested >= 30:
            break
    assert tested >= 30


def test_gradient_is_nonzero_for_robots_outside_the_pair():
    # robot 2 is near robot 0 in the alpha ramp: it changes alpha_0 and so A_01
    q = np.array([[0.0, 0, 1], [2.0, 0, 1], [0.6, 0.0, 1.5], [1.0, 1.7, 1.0]])
    lam, grad = FREE.gradient(q)
    fd = _finite_difference(FREE, q)
    assert lam > 0
    np.testing.assert_allclose(grad, fd, atol=1e-5)
    assert np.abs(grad[2]).max() > 1e-3


def test_compiled_spectrum_equals_lapack():
    from gcm_env.connectivity import _jacobi_fiedler

    rng = np.random.default_rng(0)
    for n in (2, 3, 4, 5, 8, 12):
        for _ in range(100):
            a = rng.uniform(0, 1, (n, n)) * (rng.uniform(0, 1, (n, n)) < 0.6)
            a = np.triu(a, 1)
            a = a + a.T
            lap = np.diag(a.sum(1)) - a
            w, vecs = np.linalg.eigh(lap)
            v = np.empty(n)
            lam = _jacobi_fiedler(lap.copy(), True, v)
            np.testing.assert_allclose(lam, w[1], atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(v), 1.0, atol=1e-12)
            np.testing.assert_allclose(lap @ v, lam * v, atol=1e-10)  # an eigenvector of lam


def test_large_fleet_takes_the_lapack_path():
    rng = np.random.default_rng(2)
    q = rng.uniform(0, 6, (20, 3))
    ev = FREE.evaluate(q)
    lap = np.diag(ev.adjacency.sum(1)) - ev.adjacency
    np.testing.assert_allclose(ev.lambda2, max(np.linalg.eigvalsh(lap)[1], 0), atol=1e-9)
    np.testing.assert_allclose(FREE.cost(q), ev.cost)


# ----------------------------------------------------------------------------- gains (issue 9)

GAINS = GCMParams(k_alpha=0.8, k_alpha_e=0.9, k_gamma_a=0.95, k_gamma_b=0.85, k_beta=0.9)


def far_obstacles(n: int = 8) -> list:
    return [Sphere([50.0 + 3 * i, 50.0, 50.0], 0.5) for i in range(n)]


def test_each_gain_counts_once_with_far_obstacles():
    params = GCMParams(k_alpha_e=0.9)
    q = tetrahedron()
    for n_obs in (0, 1, 8):
        model = GCMModel(params, ObstacleField(far_obstacles(n_obs)))
        ev = model.evaluate(q, need_weights=True)
        ref = reference_adjacency(q, params, ObstacleField(far_obstacles(n_obs)))
        np.testing.assert_allclose(ref["alpha"], 0.9, err_msg=f"{n_obs} obstacles")
        # every A_ij = alpha_i alpha_j = 0.81, so lambda2 = 4 * 0.81 for the tetrahedron
        np.testing.assert_allclose(ev.lambda2, 4 * 0.81, rtol=1e-9)
        np.testing.assert_allclose(ev.adjacency[~np.eye(4, dtype=bool)], 0.81, rtol=1e-9)


def test_a_near_obstacle_scales_alpha_by_its_unit_ramp():
    # robot 0 at d = (d_m + d_M)/2 from a sphere: its unit ramp is 0.5, alpha_0 = k * 0.5
    params = GCMParams(k_alpha_e=0.9)
    q = tetrahedron()
    d = (params.d_m + params.d_M) / 2
    ball = Sphere(q[0] + np.array([0.0, 0.0, -(0.1 + d)]), 0.1)
    field = ObstacleField([ball, *far_obstacles(5)])
    ref = reference_adjacency(q, params, field)
    np.testing.assert_allclose(ref["alpha"][0], 0.9 * 0.5, rtol=1e-9)
    ev = GCMModel(params, field).evaluate(q, need_weights=True)
    np.testing.assert_allclose(ev.weights["alpha_e"][0, 0], 0.9 * 0.5, rtol=1e-9)
    np.testing.assert_allclose(ev.weights["alpha_e"][0, 1:], 0.9)


def test_compiled_model_equals_the_reference_with_gains():
    rng = np.random.default_rng(12)
    field = ObstacleField(random_obstacles(rng, n=8))
    model = GCMModel(GAINS, field)
    for _ in range(20):
        q = tetrahedron(offset=rng.uniform(0, 3, 3)) + rng.normal(0, 0.3, (4, 3))
        ev = model.evaluate(q, need_weights=True)
        ref = reference_adjacency(q, GAINS, field)
        np.testing.assert_allclose(ev.adjacency, ref["adjacency"], atol=3e-3)
        np.testing.assert_allclose(ev.lambda2, ref["lambda2"], atol=5e-3)


def test_gradient_with_gains_matches_finite_differences():
    obstacles = [Box([1.0, 1.0, 1.0], [0.6, 0.3, 2.0], 0.4), Sphere([1.0, 2.4, 1.6], 0.3)]
    model = GCMModel(GAINS, ObstacleField(obstacles))
    rng = np.random.default_rng(5)
    base = np.array([[0.0, 0, 1], [2.0, 0, 1.2], [0.2, 2.0, 0.9], [2.2, 2.1, 1.5]])
    tested = 0
    for _ in range(200):
        q = base + rng.normal(0, 0.3, base.shape)
        lam, grad = model.gradient(q)
        vals = np.linalg.eigvalsh(
            np.diag(model.evaluate(q).adjacency.sum(1)) - model.evaluate(q).adjacency
        )
        if lam < 1e-3 or vals[2] - vals[1] < 1e-3:
            continue
        fd = _finite_difference(model, q)
        np.testing.assert_allclose(grad, fd, atol=1e-5 * (1 + np.abs(fd).max()))
        tested += 1
        if tested >= 10:
            break
    assert tested >= 10
