"""AT-RRT with a directed edge cost (``edge_cost="work"``): the graph keeps both directions."""

from __future__ import annotations

import math

import pytest

from baselines.planning.atrrt import ATRRT
from baselines.planning.pipeline import build_problem, plan_result


def test_dijkstra_follows_the_direction_of_each_edge():
    # 0 -> 1 climbs (5), 1 -> 0 descends (0.01); 0 -> 2 -> 1 is two small climbs (1 + 1)
    adj = [[], [], []]
    for u, v, w_uv, w_vu in ((0, 1, 5.0, 0.01), (0, 2, 1.0, 0.5), (2, 1, 1.0, 0.5)):
        adj[u].append((v, w_uv, w_vu))
        adj[v].append((u, w_vu, w_uv))
    dist, prev = ATRRT._dijkstra(adj, 0, target=1)
    assert dist[1] == pytest.approx(2.0) and prev[1] == 2
    to_source = ATRRT._dijkstra(adj, 0, reverse=True)  # distances from each node *to* 0
    assert to_source[1] == pytest.approx(0.01) and to_source[2] == pytest.approx(0.5)
    assert ATRRT._dijkstra(adj, 0, limit=0.5) == {0: 0.0, 2: 1.0, 1: 5.0}


@pytest.mark.parametrize("bidirectional", [True, False])
def test_work_cost_of_the_returned_path_is_its_forward_work(bidirectional):
    problem = build_problem("open", edge_cost="work")
    r = plan_result(
        problem,
        0,
        planner="atrrt",
        bidirectional=bidirectional,
        time_limit=None,
        max_iterations=1500,
    )
    st = r.stats
    assert st.solved and st.cycles_added > 0
    obj = problem.objective
    forward = backward = 0.0
    for k in range(len(r.path) - 1):
        cfg = problem.checker.motion_configs(r.path[k], r.path[k + 1], include_start=True)
        c = obj.cost(cfg)
        forward += obj.motion_cost(cfg, c)
        backward += obj.motion_cost(cfg[::-1], c[::-1])
    # the graph charged each edge in the direction it is travelled, start to goal
    assert forward == pytest.approx(st.best_solution_cost, rel=1e-6)
    assert st.best_solution_cost <= st.first_solution_cost + 1e-9
    assert math.isfinite(backward)
