"""The cost-aware shortcutter (baselines/planning/shortcut.py), held by this file's own checks.

Validity is re-checked by densifying every local path here and calling ``GCMModel.is_valid``
plus the margin box directly; the cost integral is recomputed here from ``GCMModel.cost``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.planning.pipeline import build_problem, plan_once
from baselines.planning.shortcut import ShortcutParams, Shortcutter

RES = 0.05
MARGIN = 0.05


def densify(path: np.ndarray, resolution: float = RES) -> list[np.ndarray]:
    """Each local path at ``resolution`` of robot motion (positions), both ends included."""
    out = []
    for k in range(len(path) - 1):
        a, b = path[k, :, :3], path[k + 1, :, :3]
        n = max(1, math.ceil(float(np.max(np.linalg.norm(b - a, axis=1))) / resolution - 1e-9))
        t = np.linspace(0.0, 1.0, n + 1)[:, None, None]
        q = np.zeros((n + 1,) + path.shape[1:])
        q[..., :3] = a + t * (b - a)
        out.append(q)
    return out


def cost_integral(model, path: np.ndarray) -> float:
    """Trapezoidal integral of the cost over the arc length of all positions."""
    total = 0.0
    for q in densify(path):
        c = model.cost(q)
        ds = np.linalg.norm(np.diff(q[..., :3].reshape(len(q), -1), axis=0), axis=1)
        total += float(np.sum(0.5 * (c[1:] + c[:-1]) * ds))
    return total


def assert_valid_in_margin(problem, path: np.ndarray, margin: float = MARGIN) -> None:
    s = problem.scenario
    lo, hi = s.bounds.lo + margin, s.bounds.hi - margin
    if s.planar is not None:
        lo[2], hi[2] = s.bounds.lo[2], s.bounds.hi[2]
    for k, q in enumerate(densify(path)):
        assert problem.model.is_valid(q).all(), f"local path {k} invalid"
        p = q[..., :3]
        assert np.all((p >= lo - 1e-12) & (p <= hi + 1e-12)), f"local path {k} leaves the margin"


@pytest.fixture(scope="module")
def academic():
    return build_problem("academic", margin=MARGIN)


@pytest.fixture(scope="module")
def raw(academic):
    path, st = plan_once(academic, 0, time_limit=None, max_iterations=100_000, relabel_samples=True)
    assert path is not None, st.failure
    return path


def robot_length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path[..., :3], axis=0), axis=-1).sum(0).mean())


@pytest.mark.parametrize("partial", [0.0, 0.5, 1.0])
def test_never_raises_the_cost_integral_never_breaks_validity(academic, raw, partial):
    before = cost_integral(academic.model, raw)
    sc = Shortcutter(academic.checker, academic.objective, ShortcutParams(200, partial=partial))
    res = sc.shortcut(raw, np.random.default_rng(1))
    after = cost_integral(academic.model, res.path)
    assert after <= before * (1 + 1e-9)
    assert res.integral_after <= res.integral_before * (1 + 1e-12)
    assert res.integral_after == pytest.approx(after, rel=1e-9)
    assert_valid_in_margin(academic, res.path)
    np.testing.assert_array_equal(res.path[0], raw[0])
    np.testing.assert_array_equal(res.path[-1], raw[-1])
    assert res.accepted > 0 and robot_length(res.path) < robot_length(raw)
    assert res.iterations <= 200
    assert res.accepted + res.refused_invalid + res.refused_cost == res.iterations


def test_keep_mean_never_raises_the_average_cost(academic, raw):
    mean = academic.objective.path_cost(raw).mean
    sc = Shortcutter(academic.checker, academic.objective, ShortcutParams(150, keep_mean=True))
    res = sc.shortcut(raw, np.random.default_rng(2))
    assert res.integral_after / res.length_after <= res.integral_before / res.length_before
    assert academic.objective.path_cost(res.path).mean <= mean * 1.01  # other sampling, same mean


def test_same_seed_same_result(academic, raw):
    sc = Shortcutter(academic.checker, academic.objective, ShortcutParams(100))
    a = sc.shortcut(raw, np.random.default_rng(7)).path
    b = sc.shortcut(raw, np.random.default_rng(7)).path
    np.testing.assert_array_equal(a, b)


def test_budget_stop_and_short_paths(academic, raw):
    sc = Shortcutter(academic.checker, academic.objective, ShortcutParams(50, max_failures=None))
    assert sc.shortcut(raw, np.random.default_rng(0)).iterations == 50
    calls = []
    r = sc.shortcut(raw, np.random.default_rng(0), stop=lambda: len(calls) > 3 or calls.append(1))
    assert r.stop_reason == "stopped" and r.iterations == 4
    two = raw[:2]
    assert sc.shortcut(two, np.random.default_rng(0)).stop_reason == "too_short"


def test_invalid_input_and_params_are_refused(academic, raw):
    bad = raw.copy()
    bad[1, :, :3] += 100.0  # far outside the bounds
    sc = Shortcutter(academic.checker, academic.objective)
    with pytest.raises(ValueError, match="invalid"):
        sc.shortcut(bad, np.random.default_rng(0))
    for kw in ({"iterations": -1}, {"partial": 2.0}, {"window": 0}, {"max_failures": 0}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            ShortcutParams(**kw)
