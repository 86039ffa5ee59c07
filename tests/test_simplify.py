"""The one simplifier (baselines/planning/simplify.py): the pipeline's and the harness's.

Budgets are iterations (sweeps, shortcut attempts), never seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.bench.planner import parse_spec
from baselines.bench.runner import _simplify
from baselines.planning.neb import NEBParams, NEBSmoother
from baselines.planning.pipeline import PipelineConfig, build_problem, run_pipeline
from baselines.planning.simplify import SimplifyConfig, simplify

CFG = PipelineConfig(
    time_limit=None, max_iterations=50_000, neb_iters=3, shortcut_iters=100, shortcut_rounds=2
)


@pytest.fixture(scope="module")
def problem():
    return CFG.build_problem("open")


@pytest.fixture(scope="module")
def planned(problem):
    res = run_pipeline(problem, CFG, seed=4)
    assert res.solved, res.failure
    assert not (res.stats["start_moved"] or res.stats["goal_moved"])
    return res


def _rngs(seed):
    _, neb, cut = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    return neb, cut


def test_the_pipeline_simplifies_with_simplify(problem, planned):
    out = simplify(problem, planned.raw, CFG.simplifier(), *_rngs(4))
    np.testing.assert_array_equal(out.smoothed, planned.smoothed)
    np.testing.assert_array_equal(out.path, planned.path)
    assert out.errors == []
    rounds = out.stats["shortcut"]["rounds"]
    assert len(rounds) == 2
    assert all({"shortcut", "smoother", "mean_cost", "length"} <= set(r) for r in rounds)
    assert "kept" in out.stats["shortcut"]["final"]


def test_no_rounds_is_neb_alone(problem, planned):
    config = SimplifyConfig(neb_iters=4, shortcut_rounds=0, neb=NEBParams.paper())
    out = simplify(problem, planned.raw, config, np.random.default_rng(9), np.random.default_rng(1))
    ref = NEBSmoother(problem.checker, problem.objective, NEBParams.paper()).smooth(
        planned.raw, 4, np.random.default_rng(9)
    )
    np.testing.assert_array_equal(out.path, ref.path)
    np.testing.assert_array_equal(out.smoothed, ref.path)
    assert out.stats["shortcut"] == {"rounds": []}


def test_the_final_path_is_never_costlier_than_neb_alone(problem, planned):
    out = simplify(problem, planned.raw, CFG.simplifier(), *_rngs(5))
    assert problem.checker.check_path(out.path)[0]
    neb = problem.objective.path_cost(out.smoothed)
    final = problem.objective.path_cost(out.path)
    assert final.mean <= neb.mean and final.length <= neb.length


@pytest.fixture(scope="module")
def wide():
    """A problem with a 0.3 m margin, its planned raw path, and that path with one interior
    waypoint moved 0.15 m from the floor (valid for the scenario, not for the margin)."""
    problem = build_problem("open", margin=0.3)
    res = run_pipeline(
        problem, PipelineConfig(time_limit=None, max_iterations=50_000, margin=0.3), seed=4
    )
    assert res.solved, res.failure
    path = np.array(res.raw)
    k = len(path) // 2
    path[k, int(np.argmin(path[k, :, 2])), 2] = problem.scenario.bounds.lo[2] + 0.15
    assert build_problem("open", margin=0.0).checker.check_path(path)[0]
    return problem, np.array(res.raw), path


def test_a_path_the_margin_refuses_is_returned_with_the_reason(wide):
    problem, _, hugging = wide
    out = simplify(problem, hugging, SimplifyConfig(neb_iters=2, shortcut_iters=50), *_rngs(0))
    np.testing.assert_array_equal(out.path, hugging)  # every stage gave its input back
    assert out.errors and out.errors[0].startswith("NEB: path waypoints")
    assert any(e.startswith("shortcut: local paths") for e in out.errors)


def test_the_harness_simplifies_on_the_margin_checker(wide):
    """``gcm bench``'s ``+neb`` runs the pipeline's NEB: the margin'd checker refuses a path
    that the model alone (the scenario's bounds) accepts; ``+shortcut`` adds the rounds."""
    problem, raw, hugging = wide
    with pytest.raises(ValueError, match="NEB: path waypoints"):
        _simplify(problem, parse_spec("trrt+neb3"), hugging, 0)
    neb = _simplify(problem, parse_spec("trrt+neb3"), raw, 0)
    both = _simplify(problem, parse_spec("trrt+neb3+shortcut"), raw, 0)
    assert problem.checker.check_path(neb)[0] and problem.checker.check_path(both)[0]
    a, b = problem.objective.path_cost(neb), problem.objective.path_cost(both)
    assert b.mean <= a.mean and b.length < a.length


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="SimplifyConfig.shortcut_rounds"):
        SimplifyConfig(shortcut_rounds=-1)
    with pytest.raises(ValueError, match="SimplifyConfig.neb_iters"):
        SimplifyConfig(neb_iters=1.5)
