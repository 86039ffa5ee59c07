"""What a planner returns: the path with its costs (:class:`PlanResult`) and the statistics of the
run (:class:`PlannerStats`), shared by :mod:`baselines.planning.trrt` and
:mod:`baselines.planning.atrrt`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["PlanResult", "PlannerStats", "dedupe_waypoints"]


@dataclass
class PlannerStats:
    """What a planner run did, and why it stopped.

    ``accepted`` counts nodes added by extension steps; the ``rejected_*`` counters split the
    other extension attempts by the first test that failed. ``acceptance_rate`` is the paper's
    "node acceptance" (Table III). Times are seconds of wall time from the start of ``solve``.
    """

    planner: str
    solved: bool = False
    # solved | time_limit | iteration_limit | node_limit | stopped | invalid_start | invalid_goal
    stop_reason: str = ""
    failure: str | None = None  # why no path, in words
    iterations: int = 0
    nodes: int = 0
    nodes_per_tree: list[int] = field(default_factory=list)
    accepted: int = 0
    rejected_invalid: int = 0
    rejected_expansion: int = 0
    rejected_transition: int = 0
    rejected_cost_threshold: int = 0
    null_steps: int = 0  # samples equal to their nearest node (no step, not an attempt)
    connect_attempts: int = 0
    connect_rejected_invalid: int = 0
    connect_rejected_cost: int = 0
    connect_nodes: int = 0  # nodes added by greedy connection steps
    extension_steps: int = 0  # extension="connect": steps tried beyond the first
    time_to_first_solution: float | None = None
    iterations_to_first_solution: int | None = None
    elapsed: float = 0.0
    temperatures: list[float] = field(default_factory=list)
    model_evaluations: int = 0
    cycles_added: int = 0
    first_solution_cost: float | None = None  # AT-RRT: graph cost of the first path
    best_solution_cost: float | None = None  # AT-RRT: graph cost of the returned path
    restarts: int = 0  # T-RRT: times the trees were dropped and regrown (TRRTParams.restarts)
    tree_iterations: list[int] = field(default_factory=list)  # per tree grown; sum = iterations

    @property
    def rejected(self) -> int:
        return (
            self.rejected_invalid
            + self.rejected_expansion
            + self.rejected_transition
            + self.rejected_cost_threshold
        )

    @property
    def acceptance_rate(self) -> float:
        """Accepted extension nodes over all extension attempts (0 when none)."""
        total = self.accepted + self.rejected
        return self.accepted / total if total else 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rejected"] = self.rejected
        d["acceptance_rate"] = self.acceptance_rate
        return d


@dataclass
class PlanResult:
    """A planner's answer: a path (None when none was found) and the statistics.

    Attributes:
        path: (M, N, 4) waypoints from start to goal; each consecutive pair is a valid local
            path at the checker's resolution. None when unsolved.
        costs: (M,) state costs of the waypoints.
        lambda2: (M,) their ``lambda2``.
        stats: :class:`PlannerStats`.
    """

    path: np.ndarray | None
    costs: np.ndarray | None
    lambda2: np.ndarray | None
    stats: PlannerStats

    @property
    def solved(self) -> bool:
        return self.path is not None


def dedupe_waypoints(
    q: np.ndarray, c: np.ndarray, lam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop waypoints identical to their predecessor (a step that reached the other root).

    Args:
        q: (M, N, 4) waypoints.
        c: (M,) their costs.
        lam: (M,) their ``lambda2``.

    Returns:
        copies of ``(q, c, lam)`` without the repeated waypoints.
    """
    keep = np.ones(len(q), dtype=bool)
    keep[1:] = np.any(q[1:] != q[:-1], axis=(1, 2))
    return q[keep].copy(), c[keep].copy(), lam[keep].copy()
