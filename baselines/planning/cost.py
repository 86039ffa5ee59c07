"""The planning objective: the GCM configuration cost and the costs of motions and paths.

* State cost ``c(q) = c(lambda2(q))`` (docs/gcm-model.md section 3, the paper's eq. 3).
* Edge (motion) cost, used by AT-RRT's graph search. **Choice** (the paper does not say which
  cost AT-RRT minimised): ``"integral"`` (default), the trapezoidal integral of ``c`` over the
  arc length in the space of all robot positions, ``sum_k (c_k + c_{k+1}) / 2 * |P_{k+1} - P_k|``
  with ``P`` the ``3N`` stacked positions. It is additive (Dijkstra applies), and over a
  path it equals *average cost x length*, so it rewards low average cost without rewarding
  detours. ``"work"``, Devaurs et al.'s mechanical work ``sum max(0, c_{k+1} - c_k)`` plus
  ``work_epsilon`` times the length, is the alternative (T-RRT* and OMPL's default).
* Average path cost (the paper's Table II figure): resample the path uniformly by arc length
  in the space of all robot positions (at least 200 samples) and take the mean of ``c``; also
  the maximum and the mechanical work over the same samples.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from baselines.planning.space import FleetSpace

EDGE_COSTS = ("integral", "work")


@dataclass(frozen=True)
class PathCost:
    """Cost figures of one path (docs/gcm-model.md section 3).

    Attributes:
        mean: average cost over the arc-length samples (the paper's "average cost").
        max: largest sampled cost.
        work: mechanical work ``sum max(0, c_{k+1} - c_k)`` over the samples.
        length: arc length in the space of all robot positions, m.
        n_samples: number of samples used.
    """

    mean: float
    max: float
    work: float
    length: float
    n_samples: int

    def to_dict(self) -> dict:
        return asdict(self)


def resample_by_arc_length(space: FleetSpace, path: np.ndarray, n_samples: int) -> np.ndarray:
    """``n_samples`` configurations uniformly spaced by arc length along ``path`` (M, N, 4).

    Arc length is measured in the space of all ``3N`` robot positions; yaw is interpolated
    along the shortest angle within each segment. Returns (n_samples, N, 4); the first and last
    samples are the path's ends. A path of zero length returns its first waypoint repeated.
    """
    path = space.check_shape(path, "path")
    if n_samples < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples}")
    flat = path[:, :, :3].reshape(len(path), -1)
    seg = np.linalg.norm(np.diff(flat, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if len(path) == 1 or total <= 0:
        return np.repeat(path[:1], n_samples, axis=0)
    s = np.linspace(0.0, total, n_samples)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(seg[k] > 0, (s - cum[k]) / np.where(seg[k] > 0, seg[k], 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    a, b = path[k], path[k + 1]
    out = np.empty((n_samples,) + path.shape[1:])
    out[..., :3] = a[..., :3] + t[:, None, None] * (b[..., :3] - a[..., :3])
    dyaw = (b[..., 3] - a[..., 3] + math.pi) % (2 * math.pi) - math.pi
    out[..., 3] = (a[..., 3] + t[:, None] * dyaw + math.pi) % (2 * math.pi) - math.pi
    out[-1] = path[-1]
    return out


class GCMObjective:
    """The GCM cost as a planning objective.

    Args:
        model: a ``GCMModel`` (anything with ``cost(q (..., N, 4)) -> (...)``).
        space: the fleet space (arc length, interpolation).
        edge_cost: ``"integral"`` (default) or ``"work"``, see the module docstring.
        work_epsilon: weight of the length term of ``"work"``, cost units per metre.
        min_samples: at least this many samples for :meth:`path_cost` (default 200).
        sample_spacing: and at most this arc length between samples, m (default 0.05), so a
            long path is not under-sampled.
        max_samples: but never more than this many (``None``: no cap). The arc length is the
            fleet's (all 3N coordinates), so the spacing rule asks for sqrt(N) times more
            samples of a larger fleet; a time-limited pipeline caps it from its budget
            (:meth:`capped`, :func:`baselines.planning.pipeline.run_pipeline`).
    """

    def __init__(
        self,
        model,
        space: FleetSpace,
        *,
        edge_cost: str = "integral",
        work_epsilon: float = 0.01,
        min_samples: int = 200,
        sample_spacing: float = 0.05,
        max_samples: int | None = None,
    ) -> None:
        if edge_cost not in EDGE_COSTS:
            raise ValueError(f"edge_cost must be one of {EDGE_COSTS}, got {edge_cost!r}")
        if min_samples < 2:
            raise ValueError(f"min_samples must be >= 2, got {min_samples}")
        if not sample_spacing > 0:
            raise ValueError(f"sample_spacing must be > 0 m, got {sample_spacing}")
        self.model = model
        self.space = space
        self.edge_cost = edge_cost
        self.work_epsilon = float(work_epsilon)
        self.min_samples = int(min_samples)
        self.sample_spacing = float(sample_spacing)
        if max_samples is not None and not int(max_samples) >= self.min_samples:
            raise ValueError(
                f"max_samples must be >= min_samples ({min_samples}), got {max_samples}"
            )
        self.max_samples = None if max_samples is None else int(max_samples)
        # path -> PathCost of the latest few paths: the pipeline asks for the same path's cost
        # several times (before and after shortcut rounds that changed nothing, in its stats),
        # and for a large fleet one path cost is thousands of eigenvalue problems
        self._recent: dict[tuple[int, tuple, bytes], PathCost] = {}

    def cost(self, q: np.ndarray) -> np.ndarray:
        """State cost ``c(lambda2(q))`` of configurations ``(..., N, 4)``: ``(...)``."""
        return np.asarray(self.model.cost(np.asarray(q, dtype=float)))

    def motion_cost(self, configs: np.ndarray, costs: np.ndarray) -> float:
        """Cost of a local path given its configurations (K, N, 4) and their costs (K,).

        ``configs`` must include both ends (K >= 1; K == 1 means a zero-length motion).
        """
        costs = np.asarray(costs, dtype=float)
        if len(costs) < 2:
            return 0.0
        flat = np.asarray(configs)[:, :, :3].reshape(len(costs), -1)
        ds = np.linalg.norm(np.diff(flat, axis=0), axis=1)
        if self.edge_cost == "integral":
            return float(np.sum(0.5 * (costs[1:] + costs[:-1]) * ds))
        return float(np.sum(np.maximum(0.0, np.diff(costs))) + self.work_epsilon * np.sum(ds))

    def n_samples_for(self, path: np.ndarray) -> int:
        """Number of arc-length samples :meth:`path_cost` uses for ``path``."""
        length = self.space.path_length(path)
        n = max(self.min_samples, math.ceil(length / self.sample_spacing) + 1)
        return n if self.max_samples is None else min(n, self.max_samples)

    def capped(self, max_samples: int | None) -> GCMObjective:
        """The same objective with :meth:`path_cost` sampling at most ``max_samples``
        configurations (at least ``min_samples``); ``self`` when that changes nothing."""
        if max_samples is not None:
            max_samples = max(int(max_samples), self.min_samples)
        if max_samples == self.max_samples:
            return self
        return GCMObjective(
            self.model,
            self.space,
            edge_cost=self.edge_cost,
            work_epsilon=self.work_epsilon,
            min_samples=self.min_samples,
            sample_spacing=self.sample_spacing,
            max_samples=max_samples,
        )

    def path_cost(self, path: np.ndarray, n_samples: int | None = None) -> PathCost:
        """Average, maximum cost and mechanical work of a path (M, N, 4) (docs/gcm-model.md 3)."""
        path = self.space.check_shape(path, "path")
        n = self.n_samples_for(path) if n_samples is None else int(n_samples)
        if n < 2:
            raise ValueError(f"n_samples must be >= 2, got {n}")
        key = (n, path.shape, np.ascontiguousarray(path, dtype=float).tobytes())
        if key in self._recent:
            return self._recent[key]
        samples = resample_by_arc_length(self.space, path, n)
        c = self.cost(samples)
        out = PathCost(
            mean=float(np.mean(c)),
            max=float(np.max(c)),
            work=float(np.sum(np.maximum(0.0, np.diff(c)))),
            length=self.space.path_length(path),
            n_samples=n,
        )
        self._recent[key] = out
        if len(self._recent) > 4:
            del self._recent[next(iter(self._recent))]
        return out
