"""Ground robots on a plane, simulated with pymunk (rigid bodies, contacts, friction).

Each robot is a dynamic pymunk body of mass ``mass`` (kg) carrying a circle of ``robot_radius``
(m). The scenario's obstacles become static shapes: their footprints cut at the robots' height
(a box is a yawed rectangle, a vertical cylinder a circle, a sphere the circle of its horizontal
cross-section at that height; obstacles whose vertical extent does not contain the height are
left out). The scenario bounds are four static walls whose inner faces lie on the bounds. pymunk
resolves every contact: a robot driven into a wall stops at the wall.

Commands are velocity set-points tracked through a bounded acceleration: at every sub-step the
body gets the force ``mass * dv / h`` with ``dv = v_des - v`` clipped to ``a_max * h`` in norm
(``h`` the sub-step). The force scales with the mass, so free motion does not depend on it;
the mass decides what happens when robots push each other. Two drives:

* ``holonomic``: action ``(vx, vy, yaw_rate)`` per robot in [-1, 1], world-frame velocity scaled
  by ``v_max`` (the norm is capped at ``v_max``) and yaw rate by ``yaw_rate_max``.
* ``diff_drive``: action ``(v, omega)`` per robot in [-1, 1]: forward speed along the heading
  (negative drives backwards) scaled by ``v_max`` and yaw rate by ``yaw_rate_max``. The target
  velocity lies along the heading, so lateral slip (after a contact) is removed at up to
  ``a_max``: a simple model of wheel grip.

Yaw is kinematic: bodies have an infinite moment of inertia, so contacts never spin a robot;
the yaw rate tracks its command with at most ``yaw_acc_max`` (rad/s^2). Robots stay at the
fixed ``height`` (z). Contacts are frictionless and inelastic by default (robots slide along
walls, never bounce); pymunk tolerates an overlap of at most 1 mm between touching shapes.

Where this departs from a full ground-robot model: no wheel or motor dynamics beyond the
acceleration bound, no rolling friction, and a diff-drive robot's lateral grip is the same
``a_max`` as its longitudinal one.

The space is rebuilt on every :meth:`PlanarDynamics.reset`, so the same ``q0`` and the same
action sequence give bit-identical trajectories (pymunk is deterministic for the same calls).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

import numpy as np
import pymunk

from gcm_env.dynamics.base import check_action

if TYPE_CHECKING:
    from gcm_env.scenario import Scenario

__all__ = ["BatchedPlanar", "PlanarDynamics", "footprints"]

Drive = Literal["holonomic", "diff_drive"]

# pymunk collision types
_ROBOT, _OBSTACLE, _WALL = 1, 2, 3
_WALL_THICKNESS = 1.0  # m, thickness of the static bound walls (outside the bounds)
_SLOP = 1e-3  # m, overlap pymunk tolerates between touching shapes


def footprints(obstacles: Sequence[object], height: float) -> list[tuple[int, str, np.ndarray]]:
    """Horizontal cross-sections of solid obstacles at ``height``.

    Args:
        obstacles: scenario obstacles (``Box``, ``Cylinder``, ``Sphere`` of
            :mod:`gcm_env.scenario`).
        height: the plane's height z, m.

    Returns:
        One entry per obstacle that the plane cuts: ``(k, "poly", vertices (4, 2))`` for a box
        (counter-clockwise, m) or ``(k, "circle", [cx, cy, r])`` for a cylinder or a sphere,
        ``k`` the obstacle's index in ``obstacles``.
        Obstacles entirely above or below the plane are skipped; a sphere tangent to it
        (zero cross-section) is skipped too.

    Raises:
        TypeError: an obstacle of an unknown kind.
    """
    out: list[tuple[int, str, np.ndarray]] = []
    for k, ob in enumerate(obstacles):
        kind = type(ob).__name__
        c = np.asarray(ob.center, dtype=float)  # type: ignore[attr-defined]
        dz = abs(height - c[2])
        if kind == "Box":
            size = np.asarray(ob.size, dtype=float)  # type: ignore[attr-defined]
            if dz > size[2] / 2:
                continue
            hx, hy = size[0] / 2, size[1] / 2
            local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
            cy, sy = math.cos(ob.yaw), math.sin(ob.yaw)  # type: ignore[attr-defined]
            rot = np.array([[cy, -sy], [sy, cy]])
            out.append((k, "poly", local @ rot.T + c[:2]))
        elif kind == "Cylinder":
            if dz > ob.height / 2:  # type: ignore[attr-defined]
                continue
            out.append((k, "circle", np.array([c[0], c[1], float(ob.radius)])))  # type: ignore[attr-defined]
        elif kind == "Sphere":
            r = float(ob.radius)  # type: ignore[attr-defined]
            if dz >= r:
                continue
            out.append((k, "circle", np.array([c[0], c[1], math.sqrt(r * r - dz * dz)])))
        else:
            raise TypeError(f"unknown obstacle type {kind!r}: expected Box, Cylinder or Sphere")
    return out


class PlanarDynamics:
    """A fleet of ground robots on pymunk, at a fixed height.

    Args:
        scenario: the scenario (bounds, obstacles, start; ``scenario.planar.height`` if set).
        dt: control step, s (> 0).
        drive: ``"holonomic"`` (action ``(vx, vy, yaw_rate)``) or ``"diff_drive"``
            (action ``(v, omega)``).
        robot_radius: radius of each robot's disc, m (> 0).
        mass: mass of each robot, kg (> 0).
        height: the robots' z, m. ``None``: ``scenario.planar.height`` if the scenario has a
            planar spec, else the z of the first start robot.
        v_max: speed for an action of 1, m/s (> 0).
        yaw_rate_max: yaw rate for an action of 1, rad/s (> 0).
        a_max: largest linear acceleration the velocity tracker applies, m/s^2 (> 0).
        yaw_acc_max: largest yaw acceleration, rad/s^2 (> 0); the name of
            :class:`~gcm_env.dynamics.kinematic3d.Kinematic3D` and the trajectory limits.
        yaw_accel_max: deprecated spelling of ``yaw_acc_max`` (still accepted, with a
            ``DeprecationWarning``).
        substeps: pymunk sub-steps per ``dt``. ``None``: enough that no robot moves more than
            a quarter of its radius per sub-step at ``v_max`` (at least 4).
        friction: contact friction coefficient (>= 0); 0 lets robots slide along walls.
        elasticity: contact restitution in [0, 1]; 0 means no bounce.

    Attributes:
        n_robots: N.
        dt: control step, s.
        action_dim: 3 (holonomic) or 2 (diff_drive).
        height: the robots' z, m.
        footprint: the static obstacle cross-sections (see :func:`footprints`).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        dt: float = 0.1,
        drive: Drive = "holonomic",
        robot_radius: float = 0.2,
        mass: float = 1.0,
        height: float | None = None,
        v_max: float = 1.0,
        yaw_rate_max: float = 1.0,
        a_max: float = 2.0,
        yaw_acc_max: float = 4.0,
        substeps: int | None = None,
        friction: float = 0.0,
        elasticity: float = 0.0,
        yaw_accel_max: float | None = None,
    ) -> None:
        if yaw_accel_max is not None:
            warnings.warn(
                "PlanarDynamics: yaw_accel_max is deprecated, pass yaw_acc_max",
                DeprecationWarning,
                stacklevel=2,
            )
            yaw_acc_max = yaw_accel_max
        for name, val in (
            ("dt", dt),
            ("robot_radius", robot_radius),
            ("mass", mass),
            ("v_max", v_max),
            ("yaw_rate_max", yaw_rate_max),
            ("a_max", a_max),
            ("yaw_acc_max", yaw_acc_max),
        ):
            if not (math.isfinite(val) and val > 0):
                raise ValueError(f"{name} must be a positive finite number, got {val!r}")
        if drive not in ("holonomic", "diff_drive"):
            raise ValueError(f"drive must be 'holonomic' or 'diff_drive', got {drive!r}")
        if friction < 0 or not 0 <= elasticity <= 1:
            raise ValueError(
                f"need friction >= 0 and 0 <= elasticity <= 1, got {friction}, {elasticity}"
            )
        if height is None:
            planar = getattr(scenario, "planar", None)
            height = float(planar.height) if planar is not None else float(scenario.start[0, 2])
        if substeps is None:
            substeps = max(4, math.ceil(v_max * dt / (0.25 * robot_radius)))
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")

        self.scenario = scenario
        self.n_robots = int(scenario.n_robots)
        self.dt = float(dt)
        self.drive: Drive = drive
        self.action_dim = 3 if drive == "holonomic" else 2
        self.robot_radius = float(robot_radius)
        self.mass = float(mass)
        self.height = float(height)
        self.v_max = float(v_max)
        self.yaw_rate_max = float(yaw_rate_max)
        self.a_max = float(a_max)
        self.yaw_acc_max = float(yaw_acc_max)
        self.substeps = int(substeps)
        self.friction = float(friction)
        self.elasticity = float(elasticity)
        self.footprint = footprints(scenario.obstacles, self.height)

        self._space: pymunk.Space | None = None
        self._bodies: list[pymunk.Body] = []
        self._robot_of: dict[pymunk.Shape, int] = {}
        self._pairs: dict[str, set[tuple[int, int]]] = {}
        self._touching = np.zeros(self.n_robots, dtype=bool)
        self._omega = np.zeros(self.n_robots)
        self._yaw = np.zeros(self.n_robots)
        self.reset(scenario.start)

    # ------------------------------------------------------------------ building the space

    def _build_space(self) -> pymunk.Space:
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = 20
        space.collision_slop = _SLOP  # allowed overlap, m (pymunk's default is 0.1)
        static = space.static_body
        for k, kind, geo in self.footprint:
            if kind == "poly":
                shape: pymunk.Shape = pymunk.Poly(static, [tuple(v) for v in geo])
            else:
                shape = pymunk.Circle(static, float(geo[2]), (float(geo[0]), float(geo[1])))
            shape.collision_type = _OBSTACLE
            self._robot_of[shape] = k  # the scenario's obstacle index
            space.add(shape)
        lo, hi = self.scenario.bounds.lo[:2], self.scenario.bounds.hi[:2]
        t = _WALL_THICKNESS
        walls = (
            (lo[0] - t, lo[1] - t, lo[0], hi[1] + t),  # left
            (hi[0], lo[1] - t, hi[0] + t, hi[1] + t),  # right
            (lo[0] - t, lo[1] - t, hi[0] + t, lo[1]),  # bottom
            (lo[0] - t, hi[1], hi[0] + t, hi[1] + t),  # top
        )
        for k, (x0, y0, x1, y1) in enumerate(walls):
            wall = pymunk.Poly(static, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            wall.collision_type = _WALL
            self._robot_of[wall] = k
            space.add(wall)
        for shape in space.shapes:
            shape.friction = self.friction
            shape.elasticity = self.elasticity
        space.on_collision(_ROBOT, _OBSTACLE, pre_solve=self._on_contact, data="robot_obstacle")
        space.on_collision(_ROBOT, _WALL, pre_solve=self._on_contact, data="robot_bounds")
        space.on_collision(_ROBOT, _ROBOT, pre_solve=self._on_contact, data="robot_robot")
        return space

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, kind: str) -> None:
        a, b = arbiter.shapes
        i, j = self._robot_of[a], self._robot_of[b]
        if kind == "robot_robot":
            self._touching[[i, j]] = True
            i, j = min(i, j), max(i, j)
        else:
            if a.collision_type != _ROBOT:  # order the pair (robot, other)
                i, j = j, i
            self._touching[i] = True
        self._pairs[kind].add((i, j))

    # ------------------------------------------------------------------ protocol

    @property
    def yaw_accel_max(self) -> float:
        """Deprecated spelling of :attr:`yaw_acc_max`."""
        warnings.warn(
            "PlanarDynamics.yaw_accel_max is deprecated, read yaw_acc_max",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.yaw_acc_max

    def reset(self, q0: np.ndarray) -> None:
        """Rebuild the space with the robots at ``q0``, at rest.

        Args:
            q0: ``(n_robots, 4)``: x, y (m) and yaw (rad) are used; z is replaced by
                ``height``.

        Raises:
            ValueError: wrong shape or a non-finite entry.
        """
        q0 = np.asarray(q0, dtype=np.float64)
        if q0.shape != (self.n_robots, 4):
            raise ValueError(f"q0 has shape {q0.shape}, expected {(self.n_robots, 4)}")
        if not np.isfinite(q0).all():
            raise ValueError(f"q0 contains a non-finite value: {q0!r}")
        self._robot_of = {}
        space = self._build_space()
        self._bodies = []
        for i in range(self.n_robots):
            body = pymunk.Body(self.mass, math.inf)
            body.position = (float(q0[i, 0]), float(q0[i, 1]))
            body.angle = float(q0[i, 3])
            shape = pymunk.Circle(body, self.robot_radius)
            shape.collision_type = _ROBOT
            shape.friction = self.friction
            shape.elasticity = self.elasticity
            self._robot_of[shape] = i
            space.add(body, shape)
            self._bodies.append(body)
        self._space = space
        self._omega = np.zeros(self.n_robots)
        self._yaw = q0[:, 3].copy()
        self._clear_contacts()

    def _clear_contacts(self) -> None:
        self._pairs = {"robot_obstacle": set(), "robot_robot": set(), "robot_bounds": set()}
        self._touching = np.zeros(self.n_robots, dtype=bool)

    def step(self, action: np.ndarray) -> None:
        """Advance by ``dt`` under ``action``, ``(n_robots, action_dim)`` in [-1, 1].

        Values outside [-1, 1] are clipped. Contacts touched during the step are recorded in
        :attr:`contacts`, :attr:`contact_pairs` and :attr:`in_contact`.

        Raises:
            ValueError: wrong shape or a non-finite entry.
        """
        a = check_action(action, (self.n_robots, self.action_dim))
        assert self._space is not None
        self._clear_contacts()
        omega_cmd = a[:, -1] * self.yaw_rate_max
        if self.drive == "holonomic":
            v_world = a[:, :2] * self.v_max
            speed = np.linalg.norm(v_world, axis=1, keepdims=True)
            v_world *= np.minimum(1.0, self.v_max / np.maximum(speed, 1e-12))
            speed_cmd = None
        else:
            v_world = None
            speed_cmd = a[:, 0] * self.v_max
        h = self.dt / self.substeps
        dv_max = self.a_max * h
        dw_max = self.yaw_acc_max * h
        for _ in range(self.substeps):
            self._omega += np.clip(omega_cmd - self._omega, -dw_max, dw_max)
            for i, body in enumerate(self._bodies):
                if v_world is not None:
                    tx, ty = v_world[i, 0], v_world[i, 1]
                else:
                    th = body.angle
                    tx, ty = speed_cmd[i] * math.cos(th), speed_cmd[i] * math.sin(th)
                vx, vy = body.velocity
                dvx, dvy = tx - vx, ty - vy
                n = math.hypot(dvx, dvy)
                if n > dv_max:
                    dvx, dvy = dvx * dv_max / n, dvy * dv_max / n
                body.force = (self.mass * dvx / h, self.mass * dvy / h)
                body.angular_velocity = float(self._omega[i])
            self._space.step(h)
        self._yaw = np.array([b.angle for b in self._bodies])

    # ------------------------------------------------------------------ state

    @property
    def q(self) -> np.ndarray:
        """``(n_robots, 4)``: x, y, z = ``height`` (m), yaw in [-pi, pi) (rad)."""
        q = np.empty((self.n_robots, 4))
        for i, b in enumerate(self._bodies):
            q[i, 0], q[i, 1] = b.position
        q[:, 2] = self.height
        q[:, 3] = (self._yaw + math.pi) % (2 * math.pi) - math.pi
        return q

    @property
    def velocity(self) -> np.ndarray:
        """``(n_robots, 3)`` m/s; the vertical component is 0."""
        v = np.zeros((self.n_robots, 3))
        for i, b in enumerate(self._bodies):
            v[i, 0], v[i, 1] = b.velocity
        return v

    @property
    def yaw_rate(self) -> np.ndarray:
        """``(n_robots,)`` rad/s."""
        return self._omega.copy()

    @property
    def contacts(self) -> dict[str, int]:
        """Distinct touching pairs during the last step, by kind.

        Keys: ``robot_obstacle``, ``robot_robot``, ``robot_bounds`` (a robot against a wall
        of the scenario bounds).
        """
        return {k: len(v) for k, v in self._pairs.items()}

    @property
    def contact_pairs(self) -> dict[str, list[tuple[int, int]]]:
        """The pairs behind :attr:`contacts`, sorted.

        ``robot_obstacle``: ``(robot, index in scenario.obstacles)``; ``robot_robot``: the
        smaller index first; ``robot_bounds``: ``(robot, wall)``, walls 0..3 = left, right,
        bottom, top.
        """
        return {k: sorted(v) for k, v in self._pairs.items()}

    @property
    def in_contact(self) -> np.ndarray:
        """``(n_robots,)`` bool: the robot touched anything during the last step."""
        return self._touching.copy()


class BatchedPlanar:
    """``B`` independent :class:`PlanarDynamics` fleets behind the batched interface of the
    vector env (state ``(B, N, 4)``, ``reset(q0, mask)``).

    pymunk has no batched step, so each fleet keeps its own space and steps in turn (the same
    calls as a single fleet, hence bit-identical trajectories); what the batch saves is the
    rest of the env step (measurement, scoring, observations), done once for all fleets.

    Args:
        scenario: the scenario of every fleet.
        num_fleets: B (>= 1).
        **kwargs: the arguments of :class:`PlanarDynamics`.
    """

    def __init__(self, scenario: Scenario, num_fleets: int, **kwargs) -> None:
        if int(num_fleets) < 1:
            raise ValueError(f"num_fleets must be >= 1, got {num_fleets!r}")
        self.fleets = [PlanarDynamics(scenario, **kwargs) for _ in range(int(num_fleets))]
        first = self.fleets[0]
        self.n_robots, self.dt, self.action_dim = first.n_robots, first.dt, first.action_dim
        self.drive, self.height = first.drive, first.height
        start = np.asarray(scenario.start, dtype=np.float64)
        for fleet in self.fleets:
            fleet.reset(start)

    def reset(self, q0: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Rebuild fleet i at ``q0[i]`` (``(B, N, 4)``) where ``mask`` (``(B,)`` bool) is set
        (default: every fleet)."""
        q0 = np.asarray(q0, dtype=np.float64)
        rows = range(len(self.fleets)) if mask is None else np.flatnonzero(mask)
        for i in rows:
            self.fleets[i].reset(q0[i])

    def step(self, action: np.ndarray) -> None:
        """Advance every fleet by ``dt`` under ``action`` ``(B, N, action_dim)``."""
        a = check_action(action, (len(self.fleets), self.n_robots, self.action_dim))
        for fleet, a_i in zip(self.fleets, a, strict=True):
            fleet.step(a_i)

    @property
    def q(self) -> np.ndarray:
        """``(B, N, 4)``: x, y, z = ``height``, yaw."""
        return np.stack([f.q for f in self.fleets])

    @property
    def velocity(self) -> np.ndarray:
        """``(B, N, 3)`` m/s."""
        return np.stack([f.velocity for f in self.fleets])

    @property
    def yaw_rate(self) -> np.ndarray:
        """``(B, N)`` rad/s."""
        return np.stack([f.yaw_rate for f in self.fleets])
