"""AT-RRT: the anytime T-RRT with useful cycles, the paper's optimal reference.

Devaurs, Siméon, Cortés, "Optimal path planning in complex cost spaces with sampling-based
algorithms", IEEE T-ASE 2016 (AT-RRT), docs/gcm-model.md section 5; useful cycles after
Nieuwenhuisen and Overmars, "Useful cycles in probabilistic roadmap graphs", ICRA 2004.

1. Run T-RRT (:class:`baselines.planning.trrt.TRRT`) until the first solution.
2. Then keep extending the tree(s) without minimal expansion control (the transition test
   stays), and for each new node add "useful cycles": an edge to each neighbour within
   ``cycle_radius`` (largest robot motion, at most ``max_cycle_neighbours`` of the nearest)
   when the local path is valid and its cost is below the current graph distance between the
   two nodes (a Dijkstra bounded by the edge's cost).
3. At the end of the budget (time, iterations, nodes), return the least-cost start-goal path
   of the graph (Dijkstra).

Edge cost (**choice**, the paper does not say): the objective's ``motion_cost``, by default the
integral of ``c`` over the arc length in the space of all positions
(:mod:`baselines.planning.cost`), so the graph search minimises average cost x length. The graph is
directed: each edge keeps the cost of each direction, since ``edge_cost="work"`` (the sum of the
cost *increases*) charges a climb going up and nothing coming back down; useful cycles test both
directions, and the final Dijkstra follows the direction of travel from start to goal.

Departures: AT-RRT was mono-directional; here the default follows T-RRT's (bidirectional):
once the two trees meet they form one graph and cycles join nodes of either tree. With
``bidirectional=False`` it is the paper's mono tree, and its first solution comes from T-RRT's
mono goal connection (greedy by default, see :mod:`baselines.planning.trrt`); the goal joins the
graph as a node (``_on_goal_added``).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from baselines.planning.result import PlannerStats, PlanResult, dedupe_waypoints
from baselines.planning.trrt import TRRT, TRRTParams, _Search
from baselines.planning.validity import MotionCheck


@dataclass(frozen=True)
class ATRRTParams(TRRTParams):
    """T-RRT's parameters plus the anytime phase's.

    Attributes:
        cycle_radius: neighbours for useful cycles lie within this largest robot motion, m.
            Default 1.5 (two default steps).
        max_cycle_neighbours: at most this many nearest neighbours are tried per new node.
        max_nodes: stop when the graph holds this many nodes (the paper: 1e4; None: no limit).
    """

    cycle_radius: float = 1.5
    max_cycle_neighbours: int = 10
    max_nodes: int | None = 10_000

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.cycle_radius) and self.cycle_radius > 0):
            raise ValueError(f"cycle_radius must be finite and > 0 m, got {self.cycle_radius}")
        if self.max_cycle_neighbours < 1:
            raise ValueError(f"max_cycle_neighbours must be >= 1, got {self.max_cycle_neighbours}")
        if self.max_nodes is not None and self.max_nodes < 2:
            raise ValueError(f"max_nodes must be >= 2 or None, got {self.max_nodes}")


class ATRRT(TRRT):
    """Anytime T-RRT: T-RRT, then useful cycles, then Dijkstra (see the module docstring).

    Args: as :class:`TRRT`, with :class:`ATRRTParams`.
    """

    name = "atrrt"

    def __init__(self, space, checker, objective, sampler, params: ATRRTParams | None = None):
        super().__init__(space, checker, objective, sampler, params or ATRRTParams())

    # ------------------------------------------------------------------ public API

    def solve(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        *,
        time_limit: float | None = 60.0,
        max_iterations: int | None = 1_000_000,
        rng: np.random.Generator | int | None = None,
        stop: Callable[[], bool] | None = None,
        progress: Callable[[PlannerStats], None] | None = None,
        progress_interval: float = 0.1,
    ) -> PlanResult:
        """Plan, improving the path until a budget ends; see :meth:`TRRT.solve`.

        Stops at ``time_limit`` s, ``max_iterations`` (default 1e6, the paper's) or
        ``params.max_nodes`` nodes, or when ``stop()`` is True; returns the least-cost path
        found (None if the trees never met).
        """
        s = self._setup(start, goal, time_limit, max_iterations, rng)
        if s.stats.stop_reason and s.stats.stop_reason != "solved":
            return self._finish(s, None)
        last_progress = s.t0
        while True:
            reason = self._run_batch(s, time_limit, max_iterations, stop)
            if reason:
                s.stats.stop_reason = reason
                break
            last_progress = self._report_progress(s, progress, progress_interval, last_progress)
        if s.connection is None:
            return self._finish(s, None)
        found = self._best_path(s)
        s.stats.best_solution_cost = found[3]
        return self._finish(s, found[:3])

    # ------------------------------------------------------------------ T-RRT hooks

    def _expansion_control(self, s: _Search) -> bool:
        return s.connection is None  # dropped once a solution exists

    def _stop_on_connection(self) -> bool:
        return False

    def _budget_exhausted(self, s: _Search, time_limit, max_iterations, stop) -> str:
        reason = super()._budget_exhausted(s, time_limit, max_iterations, stop)
        max_nodes = self.params.max_nodes
        if not reason and max_nodes is not None and s.n_global >= max_nodes:
            reason = "node_limit"
        return reason

    # ------------------------------------------------------------------ graph upkeep

    def _register(self, s: _Search, ti: int, idx: int) -> int:
        g = s.extra
        gid = int(s.trees[ti].gid[idx])
        assert gid == len(g["where"]), "global ids are allocated in order"
        g["where"].append((ti, idx))
        g["adj"].append([])
        return gid

    def _add_edge(self, s: _Search, u: int, v: int, w_uv: float, w_vu: float) -> None:
        """An edge with its cost from u to v and from v to u: adj[x] holds (y, w_xy, w_yx)."""
        adj = s.extra["adj"]
        adj[u].append((v, w_uv, w_vu))
        adj[v].append((u, w_vu, w_uv))

    def _on_root_added(self, s: _Search) -> None:
        s.extra.update(where=[], adj=[], start=0, goal=None)
        self._register(s, 0, 0)
        if self.params.bidirectional:
            s.extra["goal"] = self._register(s, 1, 0)

    def _edge_costs(self, q_a, c_a, check: MotionCheck) -> tuple[float, float]:
        """Costs of the checked local path from ``q_a`` forward and backward."""
        configs = np.concatenate([q_a[None], check.configs])
        costs = np.concatenate([[c_a], check.costs])
        forward = self.objective.motion_cost(configs, costs)
        if getattr(self.objective, "edge_cost", None) == "integral":  # symmetric
            return forward, forward
        return forward, self.objective.motion_cost(configs[::-1], costs[::-1])

    def _on_node_added(self, s: _Search, ti: int, new: int, parent: int, check: MotionCheck):
        tree = s.trees[ti]
        u = self._register(s, ti, new)
        p = int(tree.gid[parent])
        self._add_edge(s, p, u, *self._edge_costs(tree.q[parent], tree.cost[parent], check))
        if s.connection is not None:
            self._add_cycles(s, ti, new, parent)

    def _on_goal_added(self, s: _Search, parent: int, goal_node: int, check: MotionCheck):
        tree = s.trees[0]
        u = self._register(s, 0, goal_node)
        s.extra["goal"] = u
        p = int(tree.gid[parent])
        self._add_edge(s, p, u, *self._edge_costs(tree.q[parent], tree.cost[parent], check))

    def _on_connected(self, s: _Search) -> None:
        super()._on_connected(s)
        ta, na, tb, nb, check = s.connection
        if ta != tb:  # bidirectional: the connecting edge joins the trees into one graph
            a, b = s.trees[ta], s.trees[tb]
            # greedy connection: the last step landed on the node itself (zero-length edge)
            w = (0.0, 0.0) if check is None else self._edge_costs(a.q[na], a.cost[na], check)
            self._add_edge(s, int(a.gid[na]), int(b.gid[nb]), *w)
        s.stats.first_solution_cost = self._best_path(s)[3]

    # ------------------------------------------------------------------ useful cycles

    def _add_cycles(self, s: _Search, ti: int, new: int, parent: int) -> None:
        p = self.params
        q = s.trees[ti].q[new]
        c_q = float(s.trees[ti].cost[new])
        u = int(s.trees[ti].gid[new])
        skip = {u, int(s.trees[ti].gid[parent])}
        cand: list[tuple[float, int, int, int]] = []  # (motion, gid, tree, idx)
        for tj, tree in enumerate(s.trees):
            mm = tree.max_motions(q)
            for idx in np.flatnonzero(mm <= p.cycle_radius):
                gid = int(tree.gid[idx])
                if gid not in skip:
                    cand.append((float(mm[idx]), gid, tj, int(idx)))
        if not cand:
            return
        cand.sort()
        cand = cand[: p.max_cycle_neighbours]
        targets = np.stack([s.trees[tj].q[idx] for _, _, tj, idx in cand])
        checks = self.checker.check_motions(q, targets)
        edges = [
            (*self._edge_costs(q, c_q, chk), gid)
            for (_, gid, _, _), chk in zip(cand, checks, strict=True)
            if chk.valid
        ]
        if not edges:
            return
        adj = s.extra["adj"]
        out = self._dijkstra(adj, u, limit=max(e[0] for e in edges))  # u -> v
        back = self._dijkstra(adj, u, limit=max(e[1] for e in edges), reverse=True)  # v -> u
        for w_uv, w_vu, v in edges:
            if w_uv < out.get(v, math.inf) or w_vu < back.get(v, math.inf):
                self._add_edge(s, u, v, w_uv, w_vu)
                s.stats.cycles_added += 1

    # ------------------------------------------------------------------ graph search

    @staticmethod
    def _dijkstra(
        adj, source: int, limit: float = math.inf, target: int | None = None, reverse=False
    ):
        """Distances from ``source`` (dict gid -> cost) up to ``limit``; with ``target``,
        returns ``(dist, prev)`` and stops when the target is settled. With ``reverse``, the
        distances *to* ``source`` (each edge taken against its direction)."""
        side = 2 if reverse else 1
        dist = {source: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, source)]
        done = set()
        while heap:
            d, x = heapq.heappop(heap)
            if x in done:
                continue
            done.add(x)
            if x == target or d > limit:
                break
            for edge in adj[x]:
                y, nd = edge[0], d + edge[side]
                if nd < dist.get(y, math.inf):
                    dist[y] = nd
                    prev[y] = x
                    heapq.heappush(heap, (nd, y))
        return (dist, prev) if target is not None else dist

    def _best_path(self, s: _Search):
        g = s.extra
        dist, prev = self._dijkstra(g["adj"], g["start"], target=g["goal"])
        order = [g["goal"]]
        while order[-1] != g["start"]:
            order.append(prev[order[-1]])
        order.reverse()
        q = np.stack([s.trees[ti].q[i] for ti, i in (g["where"][k] for k in order)])
        c = np.array([s.trees[ti].cost[i] for ti, i in (g["where"][k] for k in order)])
        lam = np.array([s.trees[ti].lam[i] for ti, i in (g["where"][k] for k in order)])
        q, c, lam = dedupe_waypoints(q, c, lam)
        return q, c, lam, float(dist[g["goal"]])
