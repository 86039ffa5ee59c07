"""The search tree of the T-RRT planners: growing node buffers and nearest-neighbour search.

Nodes live in preallocated numpy arrays that double when full, so adding a node is O(1) and a
nearest-neighbour query is one matrix product over all nodes (``|P|^2 - 2 P.X + |X|^2`` on the
flat positions, their squared norms cached), with the yaw term added only where it can change
the answer. The metric is exactly :meth:`baselines.planning.space.FleetSpace.distance`.
"""

from __future__ import annotations

import math

import numpy as np

from baselines.planning.space import wrap_angle


class SearchTree:
    """The nodes of one search tree, with exact vectorised nearest-neighbour queries.

    Node ``i`` holds its configuration ``q[i]`` (N, 4), its state cost ``cost[i]``, its
    ``lam[i]`` (``lambda2``), its ``parent[i]`` (-1 for the root) and a global id ``gid[i]``
    (AT-RRT's graph numbers the nodes of all trees). Only the first ``n`` rows of the arrays
    are nodes. The tree also carries the planner's per-tree state: the transition test's
    ``temperature`` and failure count ``n_fail``, the refinement counter ``n_refine`` and the
    cost range ``c_min``, ``c_max`` of its nodes.

    Args:
        n_robots: fleet size ``N``.
        capacity: preallocated nodes (>= 1; doubled when full).
        yaw_weight: weight of yaw differences in the metric, m/rad (as :class:`FleetSpace`).
        temperature: initial temperature, cost units.
    """

    def __init__(self, n_robots: int, capacity: int, yaw_weight: float, temperature: float):
        self.n_robots = n_robots
        self.yaw_weight = yaw_weight
        self.n = 0
        self.q = np.empty((capacity, n_robots, 4))
        self.pos = np.empty((capacity, 3 * n_robots))  # flat positions, for distances
        self.pos_sq = np.empty(capacity)  # their squared norms
        self.cost = np.empty(capacity)
        self.lam = np.empty(capacity)
        self.parent = np.empty(capacity, dtype=np.int64)
        self.gid = np.empty(capacity, dtype=np.int64)  # global node id (AT-RRT graph)
        self.n_refine = 0
        self.temperature = temperature
        self.n_fail = 0
        self.c_min = math.inf
        self.c_max = -math.inf

    def _grow(self) -> None:
        cap = 2 * len(self.cost)
        for name in ("q", "pos", "pos_sq", "cost", "lam", "parent", "gid"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, q: np.ndarray, cost: float, lam: float, parent: int, gid: int) -> int:
        """Append a node: configuration ``q`` (N, 4), its cost and ``lambda2``, its parent's index
        (-1 for a root) and its global id. Returns the new node's index."""
        if self.n == len(self.cost):
            self._grow()
        i = self.n
        self.q[i] = q
        self.pos[i] = q[:, :3].ravel()
        self.pos_sq[i] = self.pos[i] @ self.pos[i]
        self.cost[i] = cost
        self.lam[i] = lam
        self.parent[i] = parent
        self.gid[i] = gid
        self.n += 1
        self.c_min = min(self.c_min, cost)
        self.c_max = max(self.c_max, cost)
        return i

    def sq_distances_many(self, qs: np.ndarray, lo: int = 0) -> np.ndarray:
        """Squared metric distances from nodes ``lo..n-1`` to each of ``qs`` (K, N, 4): (n-lo, K).

        Positions by one matrix product (``|P|^2 - 2 P.X + |X|^2``), yaw by wrapped
        differences, so the metric is exactly :meth:`FleetSpace.distance` squared.
        """
        d2 = self._position_sq_distances(qs, lo)
        if self.yaw_weight > 0:
            dy = wrap_angle(self.q[lo : self.n, None, :, 3] - qs[None, :, :, 3])
            d2 += (self.yaw_weight**2) * np.einsum("ijk,ijk->ij", dy, dy)
        return np.maximum(d2, 0.0)

    def nearest_many(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest node of each of ``qs`` (K, N, 4): ``(index (K,), squared distance (K,))``.

        Exact, with the yaw term computed only where it can change the answer: it lies in
        ``[0, yaw_weight**2 * N * pi**2]``, so only nodes whose position distance is within that
        of the smallest can be nearest (wrapping every yaw difference of a large tree was most
        of the planner's time).
        """
        if self.yaw_weight <= 0:
            d2 = self.sq_distances_many(qs)
            idx = np.argmin(d2, axis=0)
            return idx, d2[idx, np.arange(len(qs))]
        k = len(qs)
        pos_d2 = self._position_sq_distances(qs)
        slack = (self.yaw_weight * math.pi) ** 2 * self.n_robots * (1.0 + 1e-9) + 1e-12
        bound = pos_d2.min(axis=0) + slack
        idx = np.empty(k, dtype=np.int64)
        best = np.empty(k)
        for j in range(k):
            cand = np.flatnonzero(pos_d2[:, j] <= bound[j])
            dy = wrap_angle(self.q[cand, :, 3] - qs[j, :, 3])
            d2 = np.maximum(pos_d2[cand, j] + (self.yaw_weight**2) * np.sum(dy * dy, axis=1), 0)
            m = int(np.argmin(d2))
            idx[j], best[j] = cand[m], d2[m]
        return idx, best

    def _position_sq_distances(self, qs: np.ndarray, lo: int = 0) -> np.ndarray:
        """Squared position distances (yaw ignored, not clipped at 0) of nodes ``lo..n-1`` to
        each of ``qs`` (K, N, 4): (n-lo, K), by one matrix product."""
        n = self.n
        x = qs[:, :, :3].reshape(len(qs), -1)
        return self.pos_sq[lo:n, None] - 2.0 * (self.pos[lo:n] @ x.T) + np.einsum("ij,ij->i", x, x)

    def nearest(self, q: np.ndarray) -> int:
        """Index of the node nearest to ``q`` (N, 4) in the metric."""
        return int(self.nearest_many(q[None])[0][0])

    def max_motions(self, q: np.ndarray) -> np.ndarray:
        """Largest single-robot motion (yaw weighted) from every node to ``q``: (n,)."""
        n = self.n
        dp = (self.pos[:n] - q[:, :3].ravel()).reshape(n, self.n_robots, 3)
        d2 = np.einsum("ijk,ijk->ij", dp, dp)
        if self.yaw_weight > 0:
            d2 += (wrap_angle(self.q[:n, :, 3] - q[:, 3]) * self.yaw_weight) ** 2
        return np.sqrt(d2.max(axis=1))

    def branch(self, i: int) -> list[int]:
        """Node indices from ``i`` up to the root (inclusive)."""
        out = [i]
        while self.parent[out[-1]] >= 0:
            out.append(int(self.parent[out[-1]]))
        return out
