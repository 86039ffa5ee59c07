"""The fleet world: state, dynamics and geometry, with no notion of reward or RL.

A :class:`World` couples a :class:`~gcm_env.dynamics.base.Dynamics` (one fleet, state
``(N, 4)``) or a batched dynamics (``B`` fleets, state ``(B, N, 4)``) with the scenario's
obstacles and GCM model. After every reset or step it measures the fleet and returns a
:class:`WorldState`: the GCM evaluation (``lambda2``, cost, adjacency, per-robot alpha), the
clearance of each robot to the obstacles, which robots are out of bounds or inside another
robot's alpha cylinder, pairwise offsets and range readings along fixed directions. Every array
carries the dynamics' leading batch shape (``()`` or ``(B,)``), so the single env and the vector
env share this code. The task (:mod:`gcm_env.task`) turns a state into observations, rewards and
terminations.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numba import njit

from gcm_env.connectivity import GCMModel
from gcm_env.dynamics.base import Dynamics
from gcm_env.geometry import ObstacleField
from gcm_env.scenario import Scenario

__all__ = [
    "RAY_PATTERNS",
    "SENSOR_KEYS",
    "World",
    "WorldConfig",
    "WorldState",
    "default_ray_directions",
    "ring_ray_directions",
]


@njit(cache=True, nogil=True)
def _pair_kernel(pos, offsets, distances):
    """Pairwise offsets and distances of fleets pos (M, N, 3+) (only the first three columns
    are read)."""
    m_count, n = pos.shape[0], pos.shape[1]
    for m in range(m_count):
        for i in range(n):
            for j in range(n):
                ox = pos[m, j, 0] - pos[m, i, 0]
                oy = pos[m, j, 1] - pos[m, i, 1]
                oz = pos[m, j, 2] - pos[m, i, 2]
                offsets[m, i, j, 0] = ox
                offsets[m, i, j, 1] = oy
                offsets[m, i, j, 2] = oz
                distances[m, i, j] = math.sqrt(ox * ox + oy * oy + oz * oz)


@njit(cache=True, nogil=True)
def _bounds_rays_min(pos, dirs, lo, hi, rays):
    """Cap the readings rays (M, R) from points pos (M, 3) by the walls of the box [lo, hi]."""
    for m in range(pos.shape[0]):
        for r in range(dirs.shape[0]):
            best = rays[m, r]
            for a in range(3):
                d = dirs[r, a]
                if d > 0.0:
                    t = (hi[a] - pos[m, a]) / d
                elif d < 0.0:
                    t = (lo[a] - pos[m, a]) / d
                else:
                    continue
                if t < best:
                    best = t
            rays[m, r] = best if best > 0.0 else 0.0


def default_ray_directions() -> np.ndarray:
    """The 14 unit directions of the range sensor: the 6 axes, then the 8 cube diagonals.

    Returns:
        (14, 3) unit vectors, world frame: +x, -x, +y, -y, +z, -z, then (+-1, +-1, +-1)/sqrt(3)
        with x varying slowest.
    """
    axes = np.array(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
    )
    s = 1.0 / math.sqrt(3.0)
    diag = np.array(
        [[x, y, z] for x in (s, -s) for y in (s, -s) for z in (s, -s)],
        dtype=float,
    )
    return np.concatenate([axes, diag])


def ring_ray_directions(n_azimuth: int = 16, tilt_deg: float = 35.0) -> np.ndarray:
    """A lidar-like pattern: ``n_azimuth`` horizontal directions, half as many tilted up and
    half as many tilted down by ``tilt_deg``, then straight up and down.

    With the default 16 azimuths (22.5 degrees apart) a 0.5 m wide trunk 1.2 m away always
    falls on a horizontal ray; the 14 rays of :func:`default_ray_directions` miss it at 32 of
    72 bearings (tests/test_world.py).

    Returns:
        (2 n_azimuth + 2, 3) unit vectors (34 by default), world frame: the horizontal ring
        from +x counter-clockwise, the upper ring, the lower ring (their azimuths every second
        one of the horizontal ring), +z, -z.
    """
    if int(n_azimuth) < 2 or int(n_azimuth) % 2:
        raise ValueError(f"n_azimuth must be an even integer >= 2, got {n_azimuth!r}")
    az = 2.0 * math.pi * np.arange(int(n_azimuth)) / int(n_azimuth)
    tilt = math.radians(float(tilt_deg))
    rings = [np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1)]
    a, c = az[::2], math.cos(tilt)
    for sign in (1.0, -1.0):
        rings.append(
            np.stack([c * np.cos(a), c * np.sin(a), np.full_like(a, sign * math.sin(tilt))], 1)
        )
    rings.append(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    return np.concatenate(rings)


#: The range-sensor patterns a :class:`WorldConfig` can name (``rays=``).
RAY_PATTERNS = {"cube": default_ray_directions, "ring": ring_ray_directions}


@dataclass(frozen=True)
class WorldConfig:
    """The world's range sensor (the envs' ``world_config``; every robot carries the same one).

    Attributes:
        rays: the sensor's directions, a name of :data:`RAY_PATTERNS`: ``"cube"`` (default: the
            6 axes and 8 cube diagonals, 14 readings per robot) or ``"ring"`` (a lidar-like
            pattern of 34: 16 horizontal, 8 tilted up, 8 down, up and down;
            :func:`ring_ray_directions`). It sets the ``rays`` slices of the observations, so a
            policy runs only with the pattern it was trained on.
        ray_range: range cap of the sensor, m (> 0); the observations divide readings by it.
        rays_see_bounds: whether the sensor also sees the walls of the bounds box.
    """

    rays: str = "cube"
    ray_range: float = 2.0
    rays_see_bounds: bool = True

    def __post_init__(self) -> None:
        if self.rays not in RAY_PATTERNS:
            raise ValueError(
                f"WorldConfig.rays must be one of {sorted(RAY_PATTERNS)}, got {self.rays!r}"
            )
        r = self.ray_range
        if isinstance(r, bool | str) or not (np.isfinite(r) and r > 0):
            raise ValueError(f"WorldConfig.ray_range must be finite and > 0, got {r!r}")
        if not isinstance(self.rays_see_bounds, bool | np.bool_):
            raise ValueError(
                f"WorldConfig.rays_see_bounds must be true or false, got {self.rays_see_bounds!r}"
            )

    def ray_directions(self) -> np.ndarray:
        """(R, 3) unit directions of the pattern ``rays``."""
        return RAY_PATTERNS[self.rays]()


#: The :class:`WorldConfig` fields that ``task_config`` carried before they moved to the world
#: (saved models and datasets record ``task_config={"rays": "ring"}``; the envs map them over).
SENSOR_KEYS: tuple[str, ...] = ("rays", "ray_range", "rays_see_bounds")


@dataclass
class WorldState:
    """What the world measured after a reset or step. ``*b`` is the batch shape (``()`` or
    ``(B,)``); the arrays are fresh (the world does not overwrite them later).

    Attributes:
        q: (*b, N, 4) configuration: x, y, z (m), yaw (rad).
        velocity: (*b, N, 3) m/s.
        yaw_rate: (*b, N) rad/s.
        lambda2: (*b,) algebraic connectivity of the GCM graph.
        cost: (*b,) GCM cost c(lambda2), in (0, c_max].
        adjacency: (*b, N, N) GCM adjacency, entries in [0, 1] with the default gains.
        alpha: (*b, N) per-robot hard-requirement weight alpha_i (0: a hard violation).
        clearance: (*b, N) distance of each robot to the nearest obstacle, m (inf if none).
        in_bounds: (*b, N) bool, robot inside the scenario bounds.
        in_cylinder: (*b, N) bool, robot inside another robot's alpha cylinder (horizontal
            distance <= dxy_min and vertical distance <= dz_min).
        near_obstacle: (*b, N) bool, robot within d_m of an obstacle. These three flags are
            the GCM model's own (:meth:`~gcm_env.connectivity.GCMModel.violations`): a robot
            is flagged exactly where the model makes its alpha_i zero.
        offsets: (*b, N, N, 3) ``offsets[..., i, j, :] = p_j - p_i``, m.
        distances: (*b, N, N) ``|p_j - p_i|``, m.
        rays: (*b, N, R) range readings, m, in [0, ray_range] (obstacles and bounds walls),
            or None when the world has no ray directions.
        lambda2_grad: (*b, N, 3) ``d lambda2 / d p_i``, 1/m, when the world's
            ``measure_gradient`` is set (else None).
    """

    q: np.ndarray
    velocity: np.ndarray
    yaw_rate: np.ndarray
    lambda2: np.ndarray
    cost: np.ndarray
    adjacency: np.ndarray
    alpha: np.ndarray
    clearance: np.ndarray
    in_bounds: np.ndarray
    in_cylinder: np.ndarray
    near_obstacle: np.ndarray
    offsets: np.ndarray
    distances: np.ndarray
    rays: np.ndarray | None
    lambda2_grad: np.ndarray | None = None


class World:
    """One fleet (or a batch of fleets) moving among a scenario's obstacles.

    Args:
        scenario: the problem (bounds, obstacles, GCM parameters).
        dynamics: the motion model; its ``q`` has shape ``(N, 4)`` or ``(B, N, 4)`` with
            ``N = scenario.n_robots``.
        ray_directions: (R, 3) unit directions of the range sensor (world frame), or None for
            no range readings.
        ray_range: range cap of the sensor, m (> 0).
        rays_see_bounds: whether the range sensor also sees the walls of the bounds box.
        model: a prebuilt GCM model of ``scenario`` (built from the scenario if None).

    :meth:`from_config` builds the world of a :class:`WorldConfig` (what the envs do).
    """

    def __init__(
        self,
        scenario: Scenario,
        dynamics: Dynamics,
        *,
        ray_directions: np.ndarray | None = None,
        ray_range: float = WorldConfig.ray_range,
        rays_see_bounds: bool = WorldConfig.rays_see_bounds,
        model: GCMModel | None = None,
    ) -> None:
        n = scenario.n_robots
        if dynamics.n_robots != n:
            raise ValueError(
                f"dynamics has {dynamics.n_robots} robots, scenario {scenario.name!r} has {n}"
            )
        if not ray_range > 0:
            raise ValueError(f"ray_range must be > 0, got {ray_range!r}")
        self.scenario = scenario
        self.dynamics = dynamics
        self.model = model if model is not None else GCMModel.from_scenario(scenario)
        self.field: ObstacleField = self.model.field
        self.ray_range = float(ray_range)
        self.rays_see_bounds = bool(rays_see_bounds)
        self.ray_directions = None
        if ray_directions is not None:
            d = np.asarray(ray_directions, dtype=np.float64)
            if d.ndim != 2 or d.shape[1] != 3:
                raise ValueError(f"ray_directions must be (R, 3), got shape {d.shape}")
            norm = np.linalg.norm(d, axis=1)
            if not np.allclose(norm, 1.0, atol=1e-9):
                raise ValueError(f"ray_directions must be unit vectors, norms {norm}")
            self.ray_directions = d
        self._lo = scenario.bounds.lo
        self._hi = scenario.bounds.hi
        # also measure d lambda2 / d p_i (WorldState.lambda2_grad): a task's observation asks
        self.measure_gradient = False
        self._thread_min: int | None = None  # see use_threads
        self._pool: ThreadPoolExecutor | None = None
        self._pool_pid = 0

    @classmethod
    def from_config(
        cls,
        scenario: Scenario,
        dynamics: Dynamics,
        config: WorldConfig | None = None,
        *,
        model: GCMModel | None = None,
    ) -> World:
        """The world whose range sensor ``config`` describes (default :class:`WorldConfig`)."""
        cfg = config if config is not None else WorldConfig()
        return cls(
            scenario,
            dynamics,
            ray_directions=cfg.ray_directions(),
            ray_range=cfg.ray_range,
            rays_see_bounds=cfg.rays_see_bounds,
            model=model,
        )

    @property
    def n_rays(self) -> int:
        """Range readings per robot (0 without a sensor)."""
        return 0 if self.ray_directions is None else len(self.ray_directions)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading shape of every state array: ``()`` for one fleet, ``(B,)`` for a batch."""
        return self.dynamics.q.shape[:-2]

    def reset(self, q0: np.ndarray, **kwargs) -> WorldState:
        """Place the fleet(s) at ``q0`` at rest and measure (``kwargs`` go to the dynamics,
        e.g. ``mask`` for a batched one)."""
        self.dynamics.reset(q0, **kwargs)
        return self.measure()

    def step(self, action: np.ndarray) -> WorldState:
        """Advance by one dynamics step under ``action`` (in [-1, 1]) and measure."""
        self.dynamics.step(action)
        return self.measure()

    def measure(self, q: np.ndarray | None = None) -> WorldState:
        """Measure the current state (or the configuration ``q`` ``(*b, N, 4)``, at rest)."""
        dyn = self.dynamics
        if q is None:
            q = dyn.q.copy()
            velocity = dyn.velocity.copy()
            yaw_rate = dyn.yaw_rate.copy()
        else:
            q = np.array(q, dtype=np.float64)
            velocity = np.zeros(q.shape[:-1] + (3,))
            yaw_rate = np.zeros(q.shape[:-1])
        pos = np.ascontiguousarray(q[..., :3])
        pool = self._pool_for(pos)
        # The obstacle queries (clearance, rays) and the GCM model are independent: with a
        # pool they run on two cores at once (their kernels release the GIL).
        geometry = pool.submit(self._geometry, pos) if pool is not None else None
        ev = self.model.evaluate(pos, need_gradient=self.measure_gradient)
        near_obstacle, in_cylinder, outside = self.model.violations(pos)
        b, n = q.shape[:-2], q.shape[-2]
        offsets = np.empty(b + (n, n, 3))
        distances = np.empty(b + (n, n))
        _pair_kernel(q.reshape(-1, n, 4), offsets.reshape(-1, n, n, 3), distances.reshape(-1, n, n))
        clearance, rays = geometry.result() if geometry is not None else self._geometry(pos)
        return WorldState(
            q=q,
            velocity=velocity,
            yaw_rate=yaw_rate,
            lambda2=np.asarray(ev.lambda2),
            cost=np.asarray(ev.cost),
            adjacency=np.asarray(ev.adjacency),
            alpha=np.asarray(ev.alpha),
            clearance=clearance,
            in_bounds=~outside,
            in_cylinder=in_cylinder,
            near_obstacle=near_obstacle,
            offsets=offsets,
            distances=distances,
            rays=rays,
            lambda2_grad=ev.gradient,
        )

    def use_threads(self, min_robots: int = 256) -> None:
        """Measure batches of at least ``min_robots`` robots on two threads (obstacle queries
        beside the GCM model), on machines with more than one core. Results are identical;
        the vector env turns this on for its large batches."""
        self._thread_min = int(min_robots) if (os.cpu_count() or 1) > 1 else None

    def _pool_for(self, pos: np.ndarray) -> ThreadPoolExecutor | None:
        if self._thread_min is None or pos.size < 3 * self._thread_min:
            return None
        if self._pool is None or self._pool_pid != os.getpid():  # a forked child needs its own
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="gcm-world")
            self._pool_pid = os.getpid()
        return self._pool

    def _geometry(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Clearance (*b, N) and range readings (*b, N, R) or None at positions ``pos``."""
        rays = self._rays(pos) if self.ray_directions is not None else None
        return self.field.min_clearance(pos), rays

    def _rays(self, pos: np.ndarray) -> np.ndarray:
        """Range readings (*b, N, R) from the robots at ``pos`` (*b, N, 3), m."""
        r = self.ray_range
        if self.field.n_obstacles:
            rays = self.field.ray_distances(pos, self.ray_directions, r)
        else:
            rays = np.full(pos.shape[:-1] + (len(self.ray_directions),), r)
        if self.rays_see_bounds:
            _bounds_rays_min(
                pos.reshape(-1, 3),
                self.ray_directions,
                self._lo,
                self._hi,
                rays.reshape(-1, rays.shape[-1]),
            )
        return rays

    def is_admissible(self, q: np.ndarray) -> bool:
        """Whether one fleet configuration ``q`` (N, 4) is a valid GCM configuration: every
        robot in bounds, farther than ``d_m`` from every obstacle, outside the others' alpha
        cylinders, and ``lambda2 >= lambda2_min`` (the model's own test)."""
        return bool(self.model.is_valid(np.asarray(q, dtype=np.float64)))

    def explain_invalid(self, q: np.ndarray) -> str | None:
        """Which requirement one configuration ``q`` (N, 4) breaks (robot, obstacle, pair or
        lambda2), or None when it is valid (the model's message)."""
        return self.model.explain_invalid(np.asarray(q, dtype=np.float64))
