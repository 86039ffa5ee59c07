"""Kinematic quadrotors driven through their flat outputs (position and yaw).

A quadrotor is differentially flat in ``(x, y, z, yaw)`` (Mellinger and Kumar, ICRA 2011): any
smooth trajectory of those four outputs can be tracked, so at the planning and learning level a
fleet is modelled here as kinematic points with a yaw, commanded in velocity under a speed limit
and an acceleration limit. The attitude loop, thrust limits and drag are left out.

One step of length ``dt`` for every robot:

1. the command ``a`` in ``[-1, 1]^4`` becomes a velocity set point
   ``v_cmd = v_max * a[:3]`` (its norm clipped to ``v_max``) and a yaw-rate set point
   ``w_cmd = yaw_rate_max * a[3]``;
2. the velocity moves toward ``v_cmd`` by at most ``a_max * dt`` (Euclidean norm of the change),
   the yaw rate toward ``w_cmd`` by at most ``yaw_acc_max * dt``;
3. position and yaw advance by the trapezoidal rule (exact under constant acceleration),
   yaw wrapped to ``[-pi, pi)``.

The same code steps one fleet (state ``(N, 4)``) or ``B`` fleets at once (state ``(B, N, 4)``),
so the vector env and the single env share it: :class:`Kinematic3D` is the single-fleet
:class:`~gcm_env.dynamics.base.Dynamics`, :class:`BatchedKinematic3D` the batched one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcm_env.dynamics.base import check_action

__all__ = ["BatchedKinematic3D", "Kinematic3D"]

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _integrate_kernel(q, v, w, a, dt, v_max, dv_max, yaw_rate_max, dw_max):
    """One step for M robots in place: q (M, 4), v (M, 3), w (M,), command a (M, 4) (clipped
    to [-1, 1] here)."""
    half_dt = 0.5 * dt
    for m in range(q.shape[0]):
        # 1. set points: velocity (norm capped at v_max) and yaw rate
        ax = min(max(a[m, 0], -1.0), 1.0)
        ay = min(max(a[m, 1], -1.0), 1.0)
        az = min(max(a[m, 2], -1.0), 1.0)
        aw = min(max(a[m, 3], -1.0), 1.0)
        cx, cy, cz = ax * v_max, ay * v_max, az * v_max
        norm = math.sqrt(cx * cx + cy * cy + cz * cz)
        if norm > v_max:
            s = v_max / norm
            cx, cy, cz = cx * s, cy * s, cz * s
        # 2. acceleration limit on the norm of the velocity change
        dx, dy, dz = cx - v[m, 0], cy - v[m, 1], cz - v[m, 2]
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        if norm > dv_max:
            s = dv_max / norm
            dx, dy, dz = dx * s, dy * s, dz * s
        dw = min(max(aw * yaw_rate_max - w[m], -dw_max), dw_max)
        # 3. trapezoidal position and yaw update, yaw wrapped to [-pi, pi)
        q[m, 0] += half_dt * (2.0 * v[m, 0] + dx)
        q[m, 1] += half_dt * (2.0 * v[m, 1] + dy)
        q[m, 2] += half_dt * (2.0 * v[m, 2] + dz)
        v[m, 0] += dx
        v[m, 1] += dy
        v[m, 2] += dz
        yaw = q[m, 3] + half_dt * (2.0 * w[m] + dw) + math.pi
        q[m, 3] = yaw - _TWO_PI * math.floor(yaw / _TWO_PI) - math.pi
        w[m] += dw


@njit(cache=True)
def rollout_kernel(q, v, w, c, hold, out, dt, v_max, dv_max, yaw_rate_max, dw_max):
    """Steps of M robots under the command c (M, 4) for ``hold`` steps, then the zero command,
    into ``out`` (H, M, 4), each step as :func:`_integrate_kernel` takes it; q, v, w are
    advanced in place. Once braking has stopped every robot (the last velocity decrement is
    exactly -v) the later steps would all repeat the last: returns how many steps it wrote."""
    zero = np.zeros_like(c)
    for t in range(out.shape[0]):
        _integrate_kernel(q, v, w, c if t < hold else zero, dt, v_max, dv_max, yaw_rate_max, dw_max)
        out[t] = q
        if t >= hold and not v.any():
            return t + 1
    return out.shape[0]


class _KinematicCore:
    """Shared state and integration for any leading batch shape (``()`` or ``(B,)``)."""

    action_dim: int = 4

    def __init__(
        self,
        batch_shape: tuple[int, ...],
        n_robots: int,
        *,
        dt: float,
        v_max: float,
        a_max: float,
        yaw_rate_max: float,
        yaw_acc_max: float,
    ) -> None:
        if int(n_robots) < 1:
            raise ValueError(f"n_robots must be >= 1, got {n_robots!r}")
        for name, value in (
            ("dt", dt),
            ("v_max", v_max),
            ("a_max", a_max),
            ("yaw_rate_max", yaw_rate_max),
            ("yaw_acc_max", yaw_acc_max),
        ):
            if not value > 0:  # also rejects NaN
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.n_robots = int(n_robots)
        self.dt = float(dt)
        self.v_max = float(v_max)
        self.a_max = float(a_max)
        self.yaw_rate_max = float(yaw_rate_max)
        self.yaw_acc_max = float(yaw_acc_max)
        self._batch_shape = tuple(batch_shape)
        self._action_shape = (*self._batch_shape, self.n_robots, self.action_dim)
        self._q = np.zeros((*self._batch_shape, self.n_robots, 4))
        self._v = np.zeros((*self._batch_shape, self.n_robots, 3))
        self._w = np.zeros((*self._batch_shape, self.n_robots))
        self._dv_max = self.a_max * self.dt
        self._dw_max = self.yaw_acc_max * self.dt
        # Flat views (M = B * N robots) for the kernel; the state arrays are never reallocated.
        self._qf = self._q.reshape(-1, 4)
        self._vf = self._v.reshape(-1, 3)
        self._wf = self._w.reshape(-1)
        self._kernel_args = (
            self.dt,
            self.v_max,
            self._dv_max,
            self.yaw_rate_max,
            self._dw_max,
        )

    # -- state -----------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """Configuration, ``(*batch, N, 4)``: x, y, z (m), yaw (rad, in [-pi, pi)). A view."""
        return self._q

    @property
    def velocity(self) -> np.ndarray:
        """Linear velocity, ``(*batch, N, 3)``, m/s. A view."""
        return self._v

    @property
    def yaw_rate(self) -> np.ndarray:
        """Yaw rate, ``(*batch, N)``, rad/s. A view."""
        return self._w

    def _check_q0(self, q0: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        q0 = np.asarray(q0, dtype=np.float64)
        if q0.shape != shape:
            raise ValueError(f"q0 has shape {q0.shape}, expected {shape}")
        if not np.isfinite(q0).all():
            raise ValueError("q0 contains a non-finite value")
        return q0

    # -- integration -----------------------------------------------------------------------
    def _integrate(self, a: np.ndarray) -> None:
        """One step under an already validated command ``a`` ``(*batch, N, 4)``."""
        _integrate_kernel(self._qf, self._vf, self._wf, a.reshape(-1, 4), *self._kernel_args)


class Kinematic3D(_KinematicCore):
    """One fleet of kinematic quadrotors (a :class:`~gcm_env.dynamics.base.Dynamics`).

    Args:
        n_robots: number of robots N.
        dt: time step, s (default 0.1).
        v_max: speed limit, m/s; also the scale of the velocity command (default 1).
        a_max: limit on the norm of the acceleration, m/s^2 (default 1).
        yaw_rate_max: yaw-rate limit and scale of the yaw command, rad/s (default 1).
        yaw_acc_max: yaw acceleration limit, rad/s^2 (default 2).

    The action of one step is ``(N, 4)``: ``(vx, vy, vz, yaw_rate)`` set points in the world
    frame, each in ``[-1, 1]`` (values outside are clipped; NaN, inf or a wrong shape raise
    ``ValueError``).
    """

    def __init__(
        self,
        n_robots: int,
        *,
        dt: float = 0.1,
        v_max: float = 1.0,
        a_max: float = 1.0,
        yaw_rate_max: float = 1.0,
        yaw_acc_max: float = 2.0,
    ) -> None:
        super().__init__(
            (),
            n_robots,
            dt=dt,
            v_max=v_max,
            a_max=a_max,
            yaw_rate_max=yaw_rate_max,
            yaw_acc_max=yaw_acc_max,
        )

    def reset(self, q0: np.ndarray) -> None:
        """Place the fleet at ``q0`` ``(N, 4)`` (m, rad) at rest."""
        q0 = self._check_q0(q0, (self.n_robots, 4))
        self._q[...] = q0
        self._q[:, 3] = np.mod(q0[:, 3] + math.pi, _TWO_PI) - math.pi
        self._v[...] = 0.0
        self._w[...] = 0.0

    def step(self, action: np.ndarray) -> None:
        """Advance by ``dt`` under ``action`` ``(N, 4)`` in [-1, 1]."""
        self._integrate(check_action(action, self._action_shape, clip=False))


class BatchedKinematic3D(_KinematicCore):
    """``n_envs`` independent fleets of kinematic quadrotors stepped together.

    Same model and arguments as :class:`Kinematic3D`; every state array gains a leading axis
    of length ``n_envs``: ``q`` is ``(B, N, 4)``, ``velocity`` ``(B, N, 3)``, ``yaw_rate``
    ``(B, N)``, and the action of one step is ``(B, N, 4)``.
    """

    def __init__(
        self,
        n_envs: int,
        n_robots: int,
        *,
        dt: float = 0.1,
        v_max: float = 1.0,
        a_max: float = 1.0,
        yaw_rate_max: float = 1.0,
        yaw_acc_max: float = 2.0,
    ) -> None:
        if int(n_envs) < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
        self.n_envs = int(n_envs)
        super().__init__(
            (self.n_envs,),
            n_robots,
            dt=dt,
            v_max=v_max,
            a_max=a_max,
            yaw_rate_max=yaw_rate_max,
            yaw_acc_max=yaw_acc_max,
        )

    def reset(self, q0: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Place fleets at rest.

        Args:
            q0: ``(B, N, 4)`` configurations, or ``(N, 4)`` for all fleets alike (m, rad).
            mask: ``(B,)`` bool; only fleets where it is true are reset (default: all).
        """
        q0 = np.asarray(q0, dtype=np.float64)
        if q0.ndim == 2:
            q0 = np.broadcast_to(q0, (self.n_envs, *q0.shape))
        q0 = self._check_q0(q0, (self.n_envs, self.n_robots, 4))
        sel = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self._q[sel] = q0[sel]
        self._q[sel, :, 3] = np.mod(q0[sel][..., 3] + math.pi, _TWO_PI) - math.pi
        self._v[sel] = 0.0
        self._w[sel] = 0.0

    def step(self, action: np.ndarray) -> None:
        """Advance every fleet by ``dt`` under ``action`` ``(B, N, 4)`` in [-1, 1]."""
        self._integrate(check_action(action, self._action_shape, clip=False))
