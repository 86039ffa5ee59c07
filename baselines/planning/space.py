"""The fleet configuration space: N robots in R^3 x S^1, with bounds, a metric and interpolation.

A fleet configuration ``q`` is a float array ``(N, 4)``: ``x, y, z`` in metres and yaw in
radians. Batches are ``(..., N, 4)``. This module knows nothing of obstacles or of the GCM
model; it plays the role of OMPL's ``StateSpace`` (distance, interpolation, bounds).

Two measures of a motion are used:

* :meth:`FleetSpace.distance`, the metric of nearest-neighbour search: the Euclidean norm over
  all ``3N`` position coordinates plus ``yaw_weight`` (m/rad) times the wrapped yaw differences,
  ``sqrt(sum_i |p_i - p'_i|^2 + sum_i (w * wrap(psi_i - psi'_i))^2)``.
* :meth:`FleetSpace.max_motion`, the largest displacement of any single robot (yaw weighted the
  same way). Steps (``steer``) and the validity resolution are expressed in it, because a
  resolution of "0.05 m of motion of any robot" is a bound on what one robot moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to ``[-pi, pi)``; same shape as ``a``."""
    return (np.asarray(a, dtype=float) + math.pi) % TWO_PI - math.pi


def max_position_motion(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest single-robot position displacement from ``a`` to ``b`` (``(..., N, 4)``, yaw
    ignored), m: ``(...)``."""
    dp = np.asarray(b, dtype=float)[..., :3] - np.asarray(a, dtype=float)[..., :3]
    return np.sqrt(np.max(np.sum(dp * dp, axis=-1), axis=-1))


def interpolate(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Configurations on the local path from ``a`` to ``b`` (both ``(N, 4)``).

    Positions move on the straight segment; yaw turns along the shortest angle and is
    returned wrapped to ``[-pi, pi)``.

    Args:
        a: (N, 4) start configuration.
        b: (N, 4) end configuration.
        t: scalar or (K,) fractions in [0, 1].

    Returns:
        (N, 4) for a scalar ``t``, else (K, N, 4). ``t = 1`` returns ``b`` exactly (with
        its yaw wrapped), so a tree node reached by a full step equals its target.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    tt = np.asarray(t, dtype=float)
    scalar = tt.ndim == 0
    tt = tt.reshape(-1, 1, 1)
    d = b - a
    d[:, 3] = (d[:, 3] + math.pi) % TWO_PI - math.pi
    out = a + tt * d
    out[..., 3] = (out[..., 3] + math.pi) % TWO_PI - math.pi
    full = tt[:, 0, 0] == 1.0
    if full.any():
        out[full, :, :3] = b[:, :3]
    return out[0] if scalar else out


def n_segments(a: np.ndarray, b: np.ndarray, resolution: float) -> int:
    """Number of equal steps needed so no robot moves more than ``resolution`` m per step."""
    d = float(max_position_motion(a, b))
    return max(1, math.ceil(d / resolution - 1e-9))


def segment_configs(
    a: np.ndarray, b: np.ndarray, resolution: float, *, include_start: bool = True
) -> np.ndarray:
    """The local path from ``a`` to ``b`` (both ``(N, 4)``) at ``resolution``.

    The one discretisation of a local path in ``baselines``: the validity checker checks these
    configurations and the NEB smoother evaluates them. With ``K = n_segments(a, b,
    resolution)``, the configurations at ``t = k / K`` are returned, so consecutive ones differ
    by at most ``resolution`` m of position for every robot, and the last is ``b``.

    Args:
        a: (N, 4) start configuration.
        b: (N, 4) end configuration.
        resolution: largest motion of any robot between consecutive configurations, m (> 0).
        include_start: include ``a`` itself (``t = 0``; default True).

    Returns:
        (K + 1, N, 4) with ``include_start``, else (K, N, 4) (``t = 1/K, ..., 1``).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 2 and a.shape == b.shape and a.shape[1] == 4:
        return _segment_configs(a, b, float(resolution), bool(include_start))
    n = n_segments(a, b, resolution)
    t = np.arange(0 if include_start else 1, n + 1) / n
    return interpolate(a, b, t)


@njit(cache=True)
def _segment_configs(a, b, resolution, include_start):
    """:func:`segment_configs` of two (N, 4) configurations, compiled.

    The same floating-point operations in the same order as :func:`n_segments` and
    :func:`interpolate` (whose numpy calls it replaces), so the configurations are identical:
    the squared displacement summed x, y, z left to right, the yaw wrapped with the modulo of
    Python and numpy, ``t = k / n``, and ``b``'s positions exactly at ``t = 1``.
    """
    n_r = a.shape[0]
    m = 0.0
    for i in range(n_r):
        dx = b[i, 0] - a[i, 0]
        dy = b[i, 1] - a[i, 1]
        dz = b[i, 2] - a[i, 2]
        sq = dx * dx + dy * dy + dz * dz
        if sq > m:
            m = sq
    n = max(1, math.ceil(math.sqrt(m) / resolution - 1e-9))
    k0 = 0 if include_start else 1
    out = np.empty((n + 1 - k0, n_r, 4))
    d = np.empty((n_r, 4))
    for i in range(n_r):
        for c in range(3):
            d[i, c] = b[i, c] - a[i, c]
        d[i, 3] = (b[i, 3] - a[i, 3] + math.pi) % TWO_PI - math.pi
    for k in range(k0, n + 1):
        t = k / n
        row = k - k0
        for i in range(n_r):
            if t == 1.0:
                for c in range(3):
                    out[row, i, c] = b[i, c]
            else:
                for c in range(3):
                    out[row, i, c] = a[i, c] + t * d[i, c]
            out[row, i, 3] = (a[i, 3] + t * d[i, 3] + math.pi) % TWO_PI - math.pi
    return out


@dataclass(frozen=True)
class FleetSpace:
    """The space of fleet configurations ``(N, 4)`` inside an axis-aligned workspace.

    Args:
        n_robots: number of robots ``N`` (>= 1).
        lo: (3,) lower corner of the workspace, m.
        hi: (3,) upper corner of the workspace, m (strictly above ``lo`` on free axes).
        yaw_weight: weight of yaw differences in the metric, m/rad (>= 0). Default 0.1: a full
            half-turn of one robot counts like 0.31 m of motion, so yaw hardly steers the search
            (no GCM weight depends on yaw) but is still carried and interpolated.
        fixed_height: if given, robots live on the plane ``z = fixed_height`` (planar
            scenarios): samplers draw only ``x, y`` and yaw.
    """

    n_robots: int
    lo: np.ndarray
    hi: np.ndarray
    yaw_weight: float = 0.1
    fixed_height: float | None = None

    def __post_init__(self) -> None:
        if int(self.n_robots) < 1:
            raise ValueError(f"n_robots must be >= 1, got {self.n_robots}")
        lo = np.array(self.lo, dtype=float).reshape(3)
        hi = np.array(self.hi, dtype=float).reshape(3)
        if not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise ValueError(f"bounds must be finite, got lo={lo.tolist()} hi={hi.tolist()}")
        n_free = 2 if self.fixed_height is not None else 3
        if not np.all(lo[:n_free] < hi[:n_free]):
            raise ValueError(f"bounds lo={lo.tolist()} must be below hi={hi.tolist()}")
        if self.fixed_height is not None and not lo[2] <= self.fixed_height <= hi[2]:
            raise ValueError(
                f"fixed_height={self.fixed_height} is outside the z bounds [{lo[2]}, {hi[2]}]"
            )
        if not (math.isfinite(self.yaw_weight) and self.yaw_weight >= 0):
            raise ValueError(f"yaw_weight must be finite and >= 0, got {self.yaw_weight}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "n_robots", int(self.n_robots))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "yaw_weight", float(self.yaw_weight))

    @classmethod
    def from_scenario(cls, scenario, yaw_weight: float = 0.1) -> FleetSpace:
        """The space of a :class:`gcm_env.scenario.Scenario` (its bounds, fleet size, plane)."""
        planar = getattr(scenario, "planar", None)
        return cls(
            n_robots=scenario.n_robots,
            lo=scenario.bounds.lo,
            hi=scenario.bounds.hi,
            yaw_weight=yaw_weight,
            fixed_height=None if planar is None else float(planar.height),
        )

    # ------------------------------------------------------------------ basic queries

    @property
    def dim(self) -> int:
        """Number of coordinates of a configuration, ``4 N``."""
        return 4 * self.n_robots

    @property
    def free_axes(self) -> int:
        """How many position axes robots move along: 3, or 2 on a plane (x, y)."""
        return 2 if self.fixed_height is not None else 3

    def check_shape(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Return ``q`` as a float array, raising ``ValueError`` unless it is ``(..., N, 4)``."""
        a = np.asarray(q, dtype=float)
        if a.ndim < 2 or a.shape[-2:] != (self.n_robots, 4):
            raise ValueError(f"{name} must have shape (..., {self.n_robots}, 4), got {a.shape}")
        return a

    def contains(self, q: np.ndarray) -> np.ndarray:
        """Whether every robot of each configuration is inside the bounds: bool ``(...)``."""
        p = np.asarray(q)[..., :3]
        return np.all((p >= self.lo) & (p <= self.hi), axis=(-1, -2))

    # ------------------------------------------------------------------ metric

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Metric distance between configurations ``(..., N, 4)`` (broadcast), m: ``(...)``."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        dp = b[..., :3] - a[..., :3]
        dy = self.yaw_weight * wrap_angle(b[..., 3] - a[..., 3])
        return np.sqrt(np.sum(dp * dp, axis=(-1, -2)) + np.sum(dy * dy, axis=-1))

    def max_motion(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Largest single-robot displacement from ``a`` to ``b`` (yaw weighted), m: ``(...)``."""
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        dp = b[..., :3] - a[..., :3]
        dy = self.yaw_weight * wrap_angle(b[..., 3] - a[..., 3])
        return np.sqrt(np.max(np.sum(dp * dp, axis=-1) + dy * dy, axis=-1))

    def max_position_motion(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Largest single-robot position displacement (yaw ignored), m: ``(...)``."""
        return max_position_motion(a, b)

    # ------------------------------------------------------------------ interpolation

    def interpolate(self, a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
        """Configurations on the local path from ``a`` to ``b``: :func:`interpolate`."""
        return interpolate(a, b, t)

    def steer(self, a: np.ndarray, b: np.ndarray, delta: float) -> tuple[np.ndarray, bool]:
        """Step from ``a`` toward ``b`` by at most ``delta`` of :meth:`max_motion`.

        Args:
            a: (N, 4) from.
            b: (N, 4) toward.
            delta: largest motion of any robot, m (> 0).

        Returns:
            ``(q, reached)``: ``q`` (N, 4) is ``b`` itself when ``b`` lies within ``delta``
            (``reached`` True), else the point of the local path at motion ``delta``.
        """
        q, reached = self.steer_many(np.asarray(a)[None], np.asarray(b)[None], delta)
        return q[0], bool(reached[0])

    def steer_many(
        self, a: np.ndarray, b: np.ndarray, delta: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`steer` for a batch: ``a``, ``b`` (K, N, 4) -> ``(q (K, N, 4), reached (K,))``.

        Row ``k`` equals ``steer(a[k], b[k], delta)``.
        """
        if not delta > 0:
            raise ValueError(f"delta must be > 0, got {delta}")
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        d = b - a
        d[..., 3] = (d[..., 3] + math.pi) % TWO_PI - math.pi
        w = self.yaw_weight
        motion = np.sqrt(np.max(np.sum(d[..., :3] ** 2, axis=-1) + (w * d[..., 3]) ** 2, axis=-1))
        reached = motion <= delta
        t = np.where(reached, 1.0, delta / np.where(reached, 1.0, motion))
        out = a + t[:, None, None] * d
        out[reached] = b[reached]
        out[..., 3] = (out[..., 3] + math.pi) % TWO_PI - math.pi
        return out, reached

    def n_segments(self, a: np.ndarray, b: np.ndarray, resolution: float) -> int:
        """Number of equal steps needed so no robot moves more than ``resolution`` m per step."""
        return n_segments(a, b, resolution)

    def discretise(self, a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray:
        """The local path from ``a`` to ``b`` at ``resolution`` (m per robot per step).

        Returns:
            (K + 1, N, 4) configurations including both ends, ``K = n_segments``: exactly
            those the validity checker checks (:func:`segment_configs`).
        """
        return segment_configs(a, b, resolution)

    def path_length(self, path: np.ndarray) -> float:
        """Arc length of a waypoint path ``(M, N, 4)`` in the space of all positions, m."""
        p = np.asarray(path, dtype=float)[..., :3].reshape(len(path), -1)
        return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
