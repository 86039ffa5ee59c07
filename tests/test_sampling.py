"""Shooting functions (baselines/planning/sampling.py): shell property, bounds, uniformity,
acceptance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.pipeline import build_problem
from baselines.planning.sampling import GCMSampler, StandardSampler, make_sampler
from baselines.planning.space import FleetSpace
from gcm_env.scenario import GCMParams, load_scenario


def test_gcm_shell_property_and_bounds():
    space = FleetSpace(4, [0, 0, 0], [12, 5, 2])
    sampler = GCMSampler(space, D=2.5, r_in=0.25)
    q, order = sampler.sample_batch_with_order(np.random.default_rng(0), 2000)
    assert q.shape == (2000, 4, 4) and order.shape == (2000, 4)
    assert np.all(np.sort(order, axis=1) == np.arange(4))  # permutations
    assert np.all(space.contains(q))
    rows = np.arange(len(q))[:, None]
    chain = q[rows, order, :3]  # positions in placement order
    d = np.linalg.norm(np.diff(chain, axis=1), axis=-1)
    assert d.min() >= 0.25 - 1e-12 and d.max() <= 2.5 + 1e-12
    assert np.all((q[..., 3] >= -math.pi) & (q[..., 3] < math.pi))
    # every robot is first sometimes: the order really is random
    assert set(order[:, 0].tolist()) == {0, 1, 2, 3}


def test_gcm_shell_is_uniform_in_volume():
    # bounds so large that no candidate is ever redrawn: the radius CDF is the volume law
    space = FleetSpace(2, [-100, -100, -100], [100, 100, 100])
    r_in, D = 0.5, 2.5
    q, order = GCMSampler(space, D=D, r_in=r_in).sample_batch_with_order(
        np.random.default_rng(1), 20000
    )
    r = np.sort(np.linalg.norm(q[:, 1, :3] - q[:, 0, :3], axis=1))
    cdf = (r**3 - r_in**3) / (D**3 - r_in**3)
    ks = np.max(np.abs(cdf - np.arange(1, len(r) + 1) / len(r)))
    assert ks < 0.015  # Kolmogorov-Smirnov, 20000 samples (critical value at 1 %: 0.0115)
    # a uniform-in-radius sampler would fail: its median radius is (r_in + D) / 2 = 1.5
    assert np.median(r) > 1.8
    # directions are isotropic
    u = (q[:, 1, :3] - q[:, 0, :3]) / r.mean()
    assert np.all(np.abs(u.mean(axis=0)) < 0.05)


def test_planar_sampling_stays_on_the_plane():
    s = load_scenario("planar_academic")
    space = FleetSpace.from_scenario(s)
    q = GCMSampler.from_params(space, s.gcm).sample_batch(np.random.default_rng(2), 500)
    assert np.all(q[..., 2] == 0.5) and np.all(space.contains(q))
    q2 = StandardSampler(space).sample_batch(np.random.default_rng(2), 50)
    assert np.all(q2[..., 2] == 0.5)


def test_same_generator_same_samples():
    space = FleetSpace(4, [0, 0, 0], [12, 5, 2])
    for sampler in (GCMSampler.from_params(space, GCMParams()), StandardSampler(space)):
        a = sampler.sample_batch(np.random.default_rng(7), 10)
        b = sampler.sample_batch(np.random.default_rng(7), 10)
        assert np.array_equal(a, b)
        assert sampler.sample(np.random.default_rng(3)).shape == (4, 4)


def test_standard_sampler_uniform_in_bounds():
    space = FleetSpace(3, [0, 0, 0], [4, 2, 1])
    q = StandardSampler(space).sample_batch(np.random.default_rng(4), 5000)
    assert np.all(space.contains(q))
    assert np.allclose(q[..., :3].reshape(-1, 3).mean(axis=0), [2, 1, 0.5], atol=0.05)


def test_gcm_samples_are_far_more_often_valid():
    """The point of GCM shooting (paper Table III): most of its samples are near-valid."""
    pb = build_problem("academic")
    rng = np.random.default_rng(5)
    gcm = make_sampler("gcm", pb.space, pb.scenario.gcm).sample_batch(rng, 3000)
    std = make_sampler("standard", pb.space, pb.scenario.gcm).sample_batch(rng, 3000)
    v_gcm = pb.checker.is_valid_batch(gcm).mean()
    v_std = pb.checker.is_valid_batch(std).mean()
    assert v_gcm > 0.2
    assert v_gcm > 10 * max(v_std, 1e-3)


def test_bad_parameters():
    space = FleetSpace(2, [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="r_in"):
        GCMSampler(space, D=1.0, r_in=1.0)
    with pytest.raises(ValueError, match="D must"):
        GCMSampler(space, D=0.0, r_in=0.0)
    with pytest.raises(ValueError, match="unknown sampler"):
        make_sampler("fancy", space, None)
    # a shell that can never fit in the bounds is reported, not looped on forever
    tiny = FleetSpace(2, [0, 0, 0], [0.1, 0.1, 0.1])
    with pytest.raises(RuntimeError, match="could not place"):
        GCMSampler(tiny, D=2.5, r_in=2.0, max_redraws=32, max_restarts=2).sample(
            np.random.default_rng(0)
        )


# ------------------------------------------------------------------ the formation sampler


def _formation(space, share=1.0, sigma=0.0, base=None):
    from baselines.planning.sampling import FormationParams, FormationSampler

    base = base if base is not None else StandardSampler(space)
    return FormationSampler(base, space, FormationParams(share=share, sigma=sigma))


def _endpoints(space, rng):
    start = StandardSampler(space).sample(rng)
    start[:, :3] = 0.5 * (space.lo + space.hi) + rng.uniform(-1, 1, (space.n_robots, 3))
    goal = start.copy()
    goal[:, :3] = goal[::-1, :3]  # another shape: the robots' places swapped
    return start, goal


def test_formation_samples_are_the_start_or_goal_shape_moved_inside_the_bounds():
    space = FleetSpace(n_robots=6, lo=np.zeros(3), hi=np.array([20.0, 15.0, 5.0]))
    rng = np.random.default_rng(0)
    start, goal = _endpoints(space, rng)
    smp = _formation(space)
    with pytest.raises(RuntimeError, match="prepare"):
        smp.sample_batch(rng, 1)
    smp.prepare(start, goal)
    q = smp.sample_batch(rng, 200)
    assert q.shape == (200, 6, 4)
    assert np.all(q[..., :3] >= space.lo) and np.all(q[..., :3] <= space.hi)
    shapes = [e[:, :3] - e[:, :3].mean(0) for e in (start, goal)]
    got = q[..., :3] - q[..., :3].mean(1, keepdims=True)
    is_start = np.all(np.isclose(got, shapes[0]), axis=(1, 2))
    is_goal = np.all(np.isclose(got, shapes[1]), axis=(1, 2))
    assert np.all(is_start | is_goal) and is_start.any() and is_goal.any()
    np.testing.assert_array_equal(
        q[is_start, :, 3], np.broadcast_to(start[:, 3], (is_start.sum(), 6))
    )
    # the centroids spread over the bounds, and the same generator gives the same samples
    assert np.ptp(q[..., 0].mean(1)) > 10.0
    smp2 = _formation(space)
    smp2.prepare(start, goal)
    np.testing.assert_array_equal(
        smp2.sample_batch(np.random.default_rng(3), 50),
        smp.sample_batch(np.random.default_rng(3), 50),
    )


def test_formation_share_jitter_plane_and_a_shape_wider_than_the_bounds():
    space = FleetSpace(n_robots=4, lo=np.zeros(3), hi=np.array([3.0, 3.0, 2.0]), fixed_height=1.0)
    start = np.array(
        [[0.1, 0.1, 1.0, 0.0], [2.9, 0.1, 1.0, 0.0], [0.1, 2.9, 1.0, 0.0], [2.9, 2.9, 1.0, 0.0]]
    )
    start[:, 0] *= 2.0  # 5.8 m wide in x: wider than the bounds
    smp = _formation(space, share=1.0, sigma=0.2)
    smp.prepare(start, start)
    q = smp.sample_batch(np.random.default_rng(1), 100)
    assert np.all(q[..., 2] == 1.0)
    assert np.all(q[..., :3] >= space.lo) and np.all(q[..., :3] <= space.hi)
    assert np.std(q[..., 1] - q[:, :1, 1]) > 0.05  # jittered, not rigid
    # share 0: the base sampler's samples
    base = StandardSampler(space)
    none = _formation(space, share=0.0, base=base)
    none.prepare(start, start)
    a = none.sample_batch(np.random.default_rng(2), 20)
    np.testing.assert_array_equal(a, base.sample_batch(np.random.default_rng(2), 20))


def test_formation_settings_and_the_automatic_rule():
    from baselines.planning.sampling import FormationParams, formation_params

    assert formation_params(None, 15) is None
    assert formation_params(None, 16) == FormationParams()
    assert formation_params(True, 2) == FormationParams()
    assert formation_params(False, 64) is None
    assert formation_params(FormationParams(min_robots=4), 4).min_robots == 4
    for bad in (dict(share=1.5), dict(sigma=-1.0), dict(min_robots=0)):
        with pytest.raises(ValueError, match="FormationParams"):
            FormationParams(**bad)
    space = FleetSpace(n_robots=3, lo=np.zeros(3), hi=np.ones(3))
    with pytest.raises(ValueError, match=r"\(3, 4\)"):
        _formation(space).prepare(np.zeros((2, 4)), np.zeros((2, 4)))


def test_large_generated_forest_is_solved_with_the_formation_sampler():
    """A 24-robot generated forest (issue 18): the planner wraps its sampler by itself from 16
    robots on, and finds a path within an iteration budget (without the formation sampler
    this seed took 18 261 iterations when it was added)."""
    from baselines.planning.pipeline import make_planner
    from baselines.planning.sampling import FormationSampler
    from gcm_env.generate import generate_forest

    problem = build_problem(generate_forest(1, n_robots=24))
    planner = make_planner(problem, "trrt", "gcm")
    assert isinstance(planner.sampler, FormationSampler)
    assert not isinstance(
        make_planner(problem, "trrt", "gcm", formation=False).sampler, FormationSampler
    )
    sc = problem.scenario
    res = planner.solve(sc.start, sc.goal, max_iterations=3000, rng=np.random.default_rng(0))
    assert res.solved, res.stats.stop_reason
    assert problem.checker.check_path(np.asarray(res.path))[0]
