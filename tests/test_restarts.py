"""T-RRT's Luby restarts: deterministic, counted, and each restart a fresh search.

Budgets are iterations: ``wall_gap`` (4 robots) needs about 20 to 230 iterations per seed, so a
base of 16 iterations makes a run restart several times.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.planning.pipeline import build_problem, make_planner
from baselines.planning.trrt import TRRTParams, luby, restart_rng

BASE = 16


@pytest.fixture(scope="module")
def problem():
    return build_problem("wall_gap")


def _solve(problem, seed, planner="trrt", **overrides):
    p = make_planner(problem, planner, **overrides)
    sc = problem.scenario
    return p.solve(sc.start, sc.goal, time_limit=None, max_iterations=5000, rng=seed)


def test_luby_sequence():
    assert [luby(i) for i in range(1, 16)] == [1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8]
    with pytest.raises(ValueError, match="i >= 1"):
        luby(0)


@pytest.mark.parametrize("base", [1, 15, 2.5])
def test_restart_base_must_be_even_whole_and_at_least_two(base):
    with pytest.raises(ValueError, match="restart_base"):
        TRRTParams(restart_base=base)


def test_restarted_run_is_deterministic_and_its_iterations_add_up(problem):
    a = _solve(problem, 1, restart_base=BASE)
    b = _solve(problem, 1, restart_base=BASE)
    st = a.stats
    assert st.solved and st.restarts >= 2, st.failure
    np.testing.assert_array_equal(a.path, b.path)
    assert st.tree_iterations == b.stats.tree_iterations
    assert sum(st.tree_iterations) == st.iterations
    # every dropped tree ran exactly its Luby budget; the last one solved within its own
    assert st.tree_iterations[:-1] == [BASE * luby(k + 1) for k in range(st.restarts)]
    assert 0 < st.tree_iterations[-1] <= BASE * luby(st.restarts + 1)
    assert st.nodes == sum(st.nodes_per_tree) < st.accepted + st.connect_nodes + 2


def test_a_restart_is_a_fresh_search_with_its_own_generator(problem):
    """The tree that solves after k restarts grows exactly as a single search seeded with
    restart k's generator: nothing of the dropped trees carries over."""
    restarted = _solve(problem, 1, restart_base=BASE)
    k = restarted.stats.restarts
    fresh = _solve(problem, restart_rng(np.random.SeedSequence(1), k, None), "trrt-single")
    assert fresh.stats.restarts == 0 and fresh.stats.tree_iterations == [fresh.stats.iterations]
    assert fresh.stats.iterations == restarted.stats.tree_iterations[-1]
    np.testing.assert_array_equal(fresh.path, restarted.path)
    assert fresh.stats.nodes_per_tree == restarted.stats.nodes_per_tree


def test_default_base_leaves_a_first_tree_solution_unchanged(problem):
    with_restarts = _solve(problem, 2)
    single = _solve(problem, 2, "trrt-single")
    assert with_restarts.stats.restarts == 0
    np.testing.assert_array_equal(with_restarts.path, single.path)


def test_failure_text_reports_the_restarts(problem):
    p = make_planner(problem, "trrt", restart_base=2)
    sc = problem.scenario
    res = p.solve(sc.start, sc.goal, time_limit=None, max_iterations=5, rng=0)
    assert res.stats.restarts == 2 and res.stats.tree_iterations == [2, 2, 1]
    assert "2 restarts, iterations per tree [2, 2, 1]" in res.stats.failure
