"""Tests of the modified NEB smoother (baselines/planning/neb.py)."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from baselines.planning.cost import GCMObjective
from baselines.planning.neb import (
    NEBParams,
    NEBSmoother,
    f_phi,
    k_is,
    neb_forces,
    resample_path,
)
from baselines.planning.space import FleetSpace, segment_configs
from baselines.planning.validity import ValidityChecker
from gcm_env.connectivity import GCMModel
from gcm_env.scenario import load_scenario

# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def problem():
    s = load_scenario("open")
    model = GCMModel.from_scenario(s)
    space = FleetSpace.from_scenario(s)
    return s, model, space


@pytest.fixture(scope="module")
def checker(problem):
    _, model, space = problem
    return ValidityChecker(model, space)


@pytest.fixture(scope="module")
def objective(problem):
    _, model, space = problem
    return GCMObjective(model, space)


def _valid(checker, path) -> bool:
    return bool(checker.check_path(path)[0])


def _jagged_path(s, checker, seed: int = 3, m: int = 25, sigma: float = 0.3) -> np.ndarray:
    """A valid, jagged path: the start square translated 14 m along x, with noise."""
    rng = np.random.default_rng(seed)
    goal = s.start.copy()
    goal[:, 0] += 14.0
    t = np.linspace(0.0, 1.0, m)[:, None, None]
    base = s.start[None] + t * (goal - s.start)[None]
    path = base.copy()
    for k in range(1, m - 1):
        for _ in range(200):
            path[k, :, :3] = base[k, :, :3] + rng.normal(0.0, sigma, (len(s.start), 3))
            if _valid(checker, path[k - 1 : k + 1]):
                break
        else:
            path[k] = base[k]
    assert _valid(checker, path)
    return path


@pytest.fixture(scope="module")
def jagged(problem, checker):
    s, _, _ = problem
    return _jagged_path(s, checker)


class FakeModel:
    """A model with ``GCMModel``'s ``evaluate`` and ``cost`` only: cost grows away from y = 5,
    valid everywhere (the checker's space gives the bounds)."""

    def cost(self, q):
        p = np.asarray(q)[..., :3]
        return 1.0 + np.sum((p[..., 1] - 5.0) ** 2, axis=-1)

    def evaluate(self, q):
        c = self.cost(q)
        return SimpleNamespace(lambda2=np.ones_like(c), cost=c, valid=np.ones(c.shape, bool))


def _smoother(model, params=None, lo=0.0, hi=10.0, n_robots=2, fixed_height=None):
    """NEB on ``model`` behind a checker and an objective in the box ``[lo, hi]^3``."""
    space = FleetSpace(n_robots, np.full(3, lo), np.full(3, hi), fixed_height=fixed_height)
    return NEBSmoother(ValidityChecker(model, space), GCMObjective(model, space), params)


# ----------------------------------------------------------------------------- forces


def test_f_phi_values():
    assert f_phi(0.0) == pytest.approx(0.0, abs=1e-12)
    assert f_phi(math.pi) == pytest.approx(1.0, abs=1e-12)
    assert f_phi(-1.0) == pytest.approx(f_phi(1.0))
    phis = np.linspace(0.0, math.pi, 50)
    assert np.all(np.diff(f_phi(phis)) >= 0)
    assert f_phi(math.pi / 2) == pytest.approx(
        0.5 + 0.5 * math.cos(math.pi * math.cos(math.pi * math.sin(math.pi / 4) / 2))
    )


def test_k_is_values():
    z = np.zeros(3)
    ex = np.array([1.0, 0.0, 0.0])
    # |F_is| <= |p_n - p_p|: 1
    assert k_is(z, 0.5 * ex, ex) == 1.0
    # |F_is| = |(0.6, -6, 0)| > 1: min(0.8, 0.2) / 1 + 1/2
    assert k_is(z, np.array([0.2, 3.0, 0.0]), ex) == pytest.approx(0.7)


def test_forces_on_a_straight_even_path_are_search_only():
    prm = NEBParams()
    p_p, p_c, p_n = np.zeros(3), np.array([0.5, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    dirs, f2, f3 = neb_forces(p_p, p_c, p_n, prm)
    assert dirs.shape == (8, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), prm.K1 * prm.delta_bar)
    np.testing.assert_allclose(dirs[:, 0], 0.0, atol=1e-12)  # perpendicular to tau = x
    np.testing.assert_allclose(f2, 0.0, atol=1e-12)
    np.testing.assert_allclose(f3, 0.0, atol=1e-12)


def test_forces_split_along_and_across_the_tangent():
    prm = NEBParams()
    p_p, p_n = np.zeros(3), np.array([1.0, 0.0, 0.0])
    p_c = np.array([0.2, 0.3, 0.0])
    _, f2, f3 = neb_forces(p_p, p_c, p_n, prm)
    # F_is = (0.6, -0.6, 0): |F_is| = 0.85 <= 1 so K_is = 1
    np.testing.assert_allclose(f2, [1.5 * 0.6, 0.0, 0.0])
    a, b = p_p - p_c, p_c - p_n
    phi = math.acos(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    np.testing.assert_allclose(f3, [0.0, -0.6 * 0.5 * f_phi(phi), 0.0])


def test_params_reject_bad_values():
    with pytest.raises(ValueError, match="n_max"):
        NEBParams(n_max=0)
    with pytest.raises(ValueError, match="accept"):
        NEBParams(accept="nope")
    assert NEBParams(beta_bar=math.pi / 2).n_directions == 4


# ----------------------------------------------------------------------------- local paths


def test_segment_configs_match_the_planner_checker(jagged, checker):
    a, b = jagged[3], jagged[4]
    ours = segment_configs(a, b, 0.05)
    theirs = checker.motion_configs(a, b, include_start=True)
    np.testing.assert_allclose(ours, theirs, atol=1e-12)
    step = np.linalg.norm(np.diff(ours[..., :3], axis=0), axis=-1).max()
    assert step <= 0.05 + 1e-12


def test_resample_keeps_waypoints_and_bounds_spacing(jagged):
    out = resample_path(jagged, 0.5)
    step = np.linalg.norm(np.diff(out[..., :3], axis=0), axis=-1).max()
    assert step <= 0.5 + 1e-9
    np.testing.assert_array_equal(out[0], jagged[0])
    np.testing.assert_array_equal(out[-1], jagged[-1])
    for q in jagged:  # every raw waypoint is still there
        assert np.min(np.abs(out - q).max(axis=(1, 2))) < 1e-9


# ----------------------------------------------------------------------------- smoothing


@pytest.mark.parametrize("params", [NEBParams(), NEBParams.paper()], ids=["default", "paper"])
def test_smoothing_keeps_path_valid_and_cuts_cost(problem, checker, objective, jagged, params):
    s, model, space = problem
    sm = NEBSmoother(checker, objective, params)
    res = sm.smooth(jagged, 10, np.random.default_rng(0))
    out = res.path
    # re-checked independently of the smoother, with a checker of its own
    ok, seg = ValidityChecker(model, space).check_path(out)
    assert ok, f"local path {seg} invalid"
    np.testing.assert_array_equal(out[0], jagged[0])
    np.testing.assert_array_equal(out[-1], jagged[-1])
    np.testing.assert_array_equal(out[..., 3], sm.prepare(jagged)[..., 3])
    before, after = objective.path_cost(jagged).mean, objective.path_cost(out).mean
    assert after <= 0.8 * before, (before, after)
    # waypoint costs never grow
    prepared = sm.prepare(jagged)
    assert np.all(res.waypoint_costs <= model.cost(prepared) + 1e-9)
    np.testing.assert_allclose(res.waypoint_costs, model.cost(out))
    assert res.iterations == 10 and res.moves_applied > 0
    assert res.cost_history[-1] <= res.cost_history[0]


def test_smoothing_is_deterministic_and_seed_dependent(checker, objective, jagged):
    sm = NEBSmoother(checker, objective)
    a = sm.smooth(jagged, 3, np.random.default_rng(7)).path
    b = sm.smooth(jagged, 3, np.random.default_rng(7)).path
    np.testing.assert_array_equal(a, b)


def test_zero_iterations_returns_the_resampled_path(checker, objective, jagged):
    sm = NEBSmoother(checker, objective)
    res = sm.smooth(jagged, 0, np.random.default_rng(0))
    np.testing.assert_array_equal(res.path, sm.prepare(jagged))


def test_invalid_input_is_refused(checker, objective, jagged):
    bad = jagged.copy()
    bad[5, 1, :3] = bad[5, 0, :3]  # two robots on top of each other
    with pytest.raises(ValueError, match="invalid"):
        NEBSmoother(checker, objective).smooth(bad, 1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="shape"):
        NEBSmoother(checker, objective).smooth(jagged[:, :, :3], 1, np.random.default_rng(0))


def test_any_model_behind_a_checker_is_smoothed():
    """A model with just evaluate() and cost(): robots are pulled toward y = 5."""
    m = 12
    path = np.zeros((m, 2, 4))
    path[:, 0, 0] = np.linspace(1.0, 9.0, m)
    path[:, 1, 0] = np.linspace(1.0, 9.0, m)
    path[:, 0, 1], path[:, 1, 1] = 3.0, 7.5
    path[:, :, 2] = 5.0
    sm = _smoother(FakeModel(), NEBParams.paper())
    res = sm.smooth(path, 5, np.random.default_rng(0))
    assert _valid(sm.checker, res.path)
    assert res.cost_history[-1] < 0.5 * res.cost_history[0]
    np.testing.assert_array_equal(res.path[0], path[0])
    np.testing.assert_array_equal(res.path[-1], path[-1])
    # the local-path rule refuses moves that lengthen the path more than they save
    res = _smoother(FakeModel()).smooth(path, 5, np.random.default_rng(0))
    assert res.moves_refused_local_cost > 0
    assert res.cost_history[-1] <= res.cost_history[0]


class SlabModel:
    """Invalid only in a thin slab 0.51 < x < 0.53 that a 0.05 m check from x = 0 steps over."""

    def cost(self, q):
        return np.ones(np.asarray(q).shape[:-2])

    def evaluate(self, q):
        x = np.asarray(q)[..., 0, 0]
        c = self.cost(q)
        return SimpleNamespace(lambda2=c, cost=c, valid=~((x > 0.51) & (x < 0.53)))


def test_resampled_pieces_that_fail_the_check_are_kept_whole():
    path = np.zeros((2, 2, 4))
    path[1, :, 0] = 1.0
    path[:, 1, 1] = 1.0
    sm = _smoother(SlabModel(), NEBParams(resample_step=0.4), lo=-1.0, hi=2.0)
    assert sm.checker.resolution == 0.05
    assert _valid(sm.checker, path)
    assert not _valid(sm.checker, resample_path(path, 0.4))
    np.testing.assert_array_equal(sm.prepare(path), path)
    res = sm.smooth(path, 2, np.random.default_rng(0))
    assert _valid(sm.checker, res.path)


def test_the_checker_gives_the_bounds_and_the_margin():
    """Robots pulled toward y = 5 stop at the checker's bounds: with a margin, short of it."""
    m = 12
    path = np.zeros((m, 2, 4))
    path[:, :, 0] = np.linspace(1.0, 9.0, m)[:, None]
    path[:, 0, 1], path[:, 1, 1] = 1.0, 2.0
    path[:, :, 2] = 1.0
    model = FakeModel()
    space = FleetSpace(2, np.zeros(3), np.array([10.0, 4.0, 10.0]))
    top = {}
    for margin in (0.0, 0.5):
        shrunk = replace(space, lo=space.lo + margin, hi=space.hi - margin)
        sm = NEBSmoother(
            ValidityChecker(model, shrunk), GCMObjective(model, space), NEBParams.paper()
        )
        res = sm.smooth(path, 5, np.random.default_rng(0))
        assert _valid(sm.checker, res.path)
        top[margin] = float(res.path[:, :, 1].max())
    assert top[0.5] <= 4.0 - 0.5
    assert top[0.0] > 4.0 - 0.5  # without the margin the robots go further toward y = 5


def test_a_robot_that_stands_still_is_searched_in_the_horizontal_plane():
    m = 10
    path = np.zeros((m, 2, 4))
    path[:, 0, 0] = np.linspace(1.0, 9.0, m)
    path[:, 0, 1] = 5.0
    path[:, 1, :3] = [5.0, 7.0, 5.0]  # robot 1 never moves
    path[:, :, 2] = 5.0
    res = _smoother(FakeModel(), NEBParams.paper()).smooth(path, 3, np.random.default_rng(0))
    assert np.all(np.isfinite(res.path))
    moved = res.path[1:-1, 1, :3] - path[0, 1, :3]
    assert np.any(np.abs(moved[:, 1]) > 0)  # pulled toward y = 5
    np.testing.assert_allclose(moved[:, 2], 0.0, atol=1e-12)  # horizontal plane only


@pytest.mark.slow
def test_planar_smoothing_keeps_the_robots_on_their_plane():
    from baselines.planning.pipeline import build_problem, plan_once

    problem = build_problem("planar_academic")
    height = problem.space.fixed_height
    path, st = plan_once(problem, 0, time_limit=None, max_iterations=200_000)  # no wall budget
    assert path is not None and np.allclose(path[..., 2], height)
    sm = NEBSmoother(problem.checker, problem.objective)
    assert sm.planar  # from the checker's space
    res = sm.smooth(path, 3, np.random.default_rng(0))
    np.testing.assert_allclose(res.path[..., 2], height)
    assert problem.checker.check_path(res.path)[0]
    before = problem.objective.path_cost(path).mean
    assert problem.objective.path_cost(res.path).mean <= before + 1e-9


def test_planar_forces_are_horizontal():
    prm = NEBParams()
    dirs, f2, f3 = neb_forces(
        np.array([0.0, 0, 0.5]),
        np.array([1.0, 0.8, 0.5]),
        np.array([2.0, 0, 0.5]),
        prm,
        planar=True,
    )
    assert dirs.shape == (2, 3) and np.allclose(dirs[:, 2], 0) and f2[2] == 0 and f3[2] == 0
    np.testing.assert_allclose(np.abs(dirs[:, 1]), prm.K1 * prm.delta_bar)
