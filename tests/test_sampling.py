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
