"""The harness's own path check and score: every path any planner returns goes through here.

The check is independent of the planners' bookkeeping and of ``ValidityChecker``: its own
straight-line interpolation of every robot's position between consecutive waypoints, at most
``resolution`` of motion of any robot between checked configurations, and the model's
``GCMModel.is_valid`` called directly (so a planner that skips checks, or reports a path it
never checked, is caught). The score is one cost for every planner: the arc-length average path
cost of ``GCMObjective.path_cost`` and the path length of ``FleetSpace.path_length``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PathCheck", "check_path", "score_path"]


@dataclass(frozen=True)
class PathCheck:
    """Verdict on one returned path.

    Attributes:
        valid: every waypoint and local path valid, starts at the start, ends at the goal.
        reason: why not, in words (``""`` when valid).
    """

    valid: bool
    reason: str = ""


def check_path(
    problem, path: np.ndarray | None, *, resolution: float = 0.05, atol: float = 1e-6
) -> PathCheck:
    """Check ``path`` (M, N, 4) against ``problem`` (a
    :class:`baselines.planning.pipeline.Problem`).

    Args:
        problem: gives the scenario (start, goal, bounds) and the model.
        path: the waypoints; yaw is not checked (no GCM weight depends on it).
        resolution: largest motion of any robot between checked configurations, m.
        atol: tolerance on the start and goal positions, m.
    """
    s = problem.scenario
    try:
        path = np.asarray(path, dtype=float)
    except (TypeError, ValueError):
        return PathCheck(False, "path is not an array of numbers")
    if path.ndim != 3 or path.shape[1:] != (s.n_robots, 4) or len(path) < 2:
        return PathCheck(False, f"path has shape {path.shape}, expected (M >= 2, {s.n_robots}, 4)")
    if not np.all(np.isfinite(path)):
        return PathCheck(False, "path holds NaN or infinity")
    pos = path[:, :, :3]
    if not np.allclose(pos[0], s.start[:, :3], atol=atol):
        return PathCheck(False, "path does not start at the start")
    if not np.allclose(pos[-1], s.goal[:, :3], atol=atol):
        return PathCheck(False, "path does not end at the goal")
    parts = [pos[:1]]
    for k in range(len(pos) - 1):
        a, b = pos[k], pos[k + 1]
        n = max(1, math.ceil(float(np.max(np.linalg.norm(b - a, axis=1))) / resolution))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None, None]
        parts.append(a + t * (b - a))
    seg = np.concatenate([[0]] + [np.full(len(p), k) for k, p in enumerate(parts[1:])])
    ok = np.asarray(problem.model.is_valid(np.concatenate(parts)), dtype=bool)
    if not ok.all():
        return PathCheck(False, f"local path {int(seg[np.flatnonzero(~ok)[0]])} is invalid")
    return PathCheck(True)


def score_path(problem, path: np.ndarray) -> dict:
    """The common figures of a path: ``{"cost": average cost, "length": m, "waypoints": M}``."""
    path = np.asarray(path, dtype=float)
    return {
        "cost": float(problem.objective.path_cost(path).mean),
        "length": float(problem.space.path_length(path)),
        "waypoints": int(len(path)),
    }
