"""The harness's own path check and score: every path any planner returns goes through here.

The check is independent of the planners' bookkeeping and of their ``ValidityChecker``: the
one path check of :func:`baselines.planning.validity.first_invalid_local_path` (every robot's
straight-line motion between consecutive waypoints, at most ``resolution`` of motion of any
robot between checked configurations) with the model's ``GCMModel.is_valid`` called directly
(the scenario's bounds, no margin), so a planner that skips checks, or reports a path it never
checked, is caught. The score is one cost for every planner: the arc-length average path
cost of ``GCMObjective.path_cost`` and the path length of ``FleetSpace.path_length``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baselines.planning.defaults import RESOLUTION
from baselines.planning.validity import first_invalid_local_path

__all__ = ["MAX_CHECKED_POSITIONS", "PathCheck", "check_path", "score_path"]

#: Robot positions one check may evaluate (configurations x robots): 160 MB of float64 (M, N, 4).
MAX_CHECKED_POSITIONS = 5_000_000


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
    problem, path: np.ndarray | None, *, resolution: float = RESOLUTION, atol: float = 1e-6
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
    motion = np.max(np.linalg.norm(np.diff(pos, axis=0), axis=2), axis=1)  # per local path
    n_checked = float(np.sum(np.maximum(1.0, np.ceil(motion / resolution)))) + 1.0
    if n_checked * s.n_robots > MAX_CHECKED_POSITIONS:  # the sweep's parent checks it: bounded
        return PathCheck(
            False,
            f"path too long to check: {n_checked:.0f} configurations at {resolution} m, at most "
            f"{MAX_CHECKED_POSITIONS // s.n_robots}",
        )
    bad = first_invalid_local_path(problem.model.is_valid, path, resolution)
    if bad >= 0:
        return PathCheck(False, f"local path {bad} is invalid")
    return PathCheck(True)


def score_path(problem, path: np.ndarray) -> dict:
    """The common figures of a path: ``{"cost": average cost, "length": m, "waypoints": M}``."""
    path = np.asarray(path, dtype=float)
    return {
        "cost": float(problem.objective.path_cost(path).mean),
        "length": float(problem.space.path_length(path)),
        "waypoints": int(len(path)),
    }
