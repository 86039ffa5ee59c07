"""The planner's fast evaluation paths give exactly (bitwise) what the general ones give.

The expert's 600 validation episodes (docs/results.md) were measured before these paths
existed, so they must not change one bit of any result.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.pipeline import build_problem
from baselines.planning.space import _segment_configs, interpolate, n_segments
from baselines.planning.validity import StateEval, _coarse_to_fine


def _reference(checker, q: np.ndarray) -> StateEval:
    """The checker's values through GCMModel.evaluate (the path before the fast ones)."""
    ev = checker.model.evaluate(q)
    return StateEval(
        valid=np.asarray(ev.valid, dtype=bool) & checker.space.contains(q),
        cost=np.asarray(ev.cost),
        lambda2=np.asarray(ev.lambda2),
    )


def _same(a: StateEval, b: StateEval) -> None:
    for f in ("valid", "cost", "lambda2"):
        x, y = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f


def _random_configs(problem, rng, n: int) -> np.ndarray:
    """Configurations near the start-goal line, some outside the margin or the bounds."""
    s = problem.scenario
    lo, hi = np.array(problem.space.lo), np.array(problem.space.hi)
    t = rng.uniform(size=(n, 1, 1))
    q = s.start + t * (s.goal - s.start)
    q[..., :3] += rng.normal(0.0, 0.4, q[..., :3].shape)
    q[::5, :, :3] = rng.uniform(lo - 0.1, hi + 0.1, q[::5, :, :3].shape)
    if problem.space.fixed_height is not None:
        q[..., 2] = problem.space.fixed_height
    return q


@pytest.mark.parametrize("name", ["academic", "planar_academic", "forest"])
def test_checker_fast_paths_are_bitwise_the_general_one(name):
    problem = build_problem(name)
    checker = problem.checker
    rng = np.random.default_rng(3)
    q = _random_configs(problem, rng, 400)
    ref = _reference(checker, q)
    assert ref.valid.any() and not ref.valid.all()
    _same(checker.evaluate(q), ref)
    _same(checker.evaluate(q[:7].reshape(7, 1, *q.shape[1:])), _reference(checker, q[:7, None]))
    for k in range(0, 400, 13):  # one robot moved, as the NEB candidates
        m = int(rng.integers(problem.space.n_robots))
        x = q[k, m, :3] + rng.normal(0.0, rng.choice([0.05, 0.5]), (11, 3))
        batch = np.repeat(q[k][None], 11, axis=0)
        batch[:, m, :3] = x
        _same(checker.evaluate_moved(q[k], m, x), _reference(checker, batch))
    with pytest.raises(ValueError, match="NaN or infinite"):
        checker.evaluate(np.full((1,) + q.shape[1:], np.nan))
    with pytest.raises(ValueError, match="NaN or infinite"):
        checker.evaluate_moved(q[0], 0, np.full((2, 3), np.inf))


def test_costs_if_valid_stops_at_invalid_and_otherwise_equals_evaluate():
    problem = build_problem("academic")
    checker = problem.checker
    rng = np.random.default_rng(4)
    q = _random_configs(problem, rng, 300)
    ev = checker.evaluate(q)
    ok = q[ev.valid]
    assert len(ok) > 40
    assert checker.costs_if_valid(ok).tobytes() == checker.evaluate(ok).cost.tobytes()
    bad = np.concatenate([ok[:30], q[~ev.valid][:1], ok[30:40]])
    assert checker.costs_if_valid(bad) is None
    for n in (1, 2, 7, 8, 9, 64, 100):
        order = _coarse_to_fine(n)
        assert sorted(order.tolist()) == list(range(n))


def test_compiled_segment_configs_are_bitwise_numpy():
    rng = np.random.default_rng(5)
    for trial in range(3000):
        n = int(rng.integers(2, 6))
        a = rng.uniform(-1.0, 13.0, (n, 4))
        b = a + rng.normal(0.0, [0.3, 1.0, 0.0, 1e-3][trial % 4], (n, 4))
        a[:, 3] = rng.uniform(-10.0, 10.0, n)
        b[:, 3] = rng.uniform(-math.pi, math.pi, n)
        res = [0.05, 0.5, 0.03][trial % 3]
        start = bool(trial % 2)
        k = n_segments(a, b, res)
        ref = interpolate(a, b, np.arange(0 if start else 1, k + 1) / k)
        out = _segment_configs(a, b, res, start)
        assert out.shape == ref.shape and out.tobytes() == ref.tobytes()
