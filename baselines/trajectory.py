"""Time-parameterisation of a fleet path under per-robot speed and acceleration limits.

The fleet follows the piecewise-linear path exactly (so every local path the planner checked is
the one flown) under **one common time law**: a scalar path parameter ``s(t)`` drives all robots
at once, so they stay synchronised and reach every waypoint together, in order.

Construction (time-optimal for these constraints, in the manner of the classical
forward/backward "velocity-limit curve" pass over a piecewise-linear path):

* Segment ``k`` (waypoints ``k`` to ``k + 1``) has displacements ``dp_i`` (m) and ``dyaw_i``
  (rad, shortest arc). Its length in ``s`` is ``l_k = max(max_i |dp_i|, r * max_i |dyaw_i|)``
  with ``r = v_max / yaw_rate_max`` (m/rad), so ``ds/dt = w`` bounds the fastest robot: every
  robot's speed is at most ``w`` and every yaw rate at most ``w / r``.
* Limits: ``w <= v_max``; ``|dw/dt| <= A_k = min(a_max, yaw_acc_max * l_k / max_i |dyaw_i|)``.
* A polyline corner needs infinite acceleration unless the fleet stops there. At waypoint
  ``k`` the velocity of robot ``i`` jumps by ``|u_i^k - u_i^{k-1}| * w`` with
  ``u^k = (dp, r dyaw) / l_k`` the unit displacement of segment ``k``; the speed there is capped
  at ``corner_jump / max_i |u_i^k - u_i^{k-1}|``. With the default ``corner_jump = 0`` the fleet
  stops at every bent corner and passes at speed through waypoints on a straight run (e.g. the
  points a resampling inserts), so accelerations are bounded everywhere. A positive
  ``corner_jump`` (m/s) trades exactness for time, as the paper's "piece-wise constant velocity
  trajectories" (section VII-C) do with ``corner_jump = inf``.
* Knot speeds come from a forward pass ``u_{k+1} = min(cap, sqrt(u_k^2 + 2 A_k l_k))`` and a
  backward pass; each segment is a trapezoidal (or triangular) profile between them.

Zero-length segments (repeated waypoints) take no time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baselines.space import wrap_angle

__all__ = ["TrajectoryLimits", "Trajectory", "time_parameterise"]


@dataclass(frozen=True)
class TrajectoryLimits:
    """Per-robot motion limits.

    Attributes:
        v_max: speed limit of every robot, m/s, > 0.
        a_max: acceleration limit of every robot, m/s^2, > 0.
        yaw_rate_max: yaw-rate limit, rad/s, > 0.
        yaw_acc_max: yaw-acceleration limit, rad/s^2 (``None``: implied
            ``a_max * yaw_rate_max / v_max``).
        corner_jump: largest velocity jump any robot may take at a waypoint, m/s (0: stop at
            every bent corner; ``inf``: piecewise-constant velocity).
    """

    v_max: float = 1.0
    a_max: float = 1.0
    yaw_rate_max: float = 1.0
    yaw_acc_max: float | None = None
    corner_jump: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "yaw_rate_max"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"TrajectoryLimits.{name} = {v!r} must be finite and > 0")
        if self.yaw_acc_max is not None and not self.yaw_acc_max > 0:
            raise ValueError(f"TrajectoryLimits.yaw_acc_max = {self.yaw_acc_max!r} must be > 0")
        if not self.corner_jump >= 0:
            raise ValueError(f"TrajectoryLimits.corner_jump = {self.corner_jump!r} must be >= 0")


class Trajectory:
    """A synchronised fleet trajectory along a piecewise-linear path.

    Attributes:
        waypoints: the path, ``(M, N, 4)``.
        times: time at which the fleet is at each waypoint, ``(M,)`` s, non-decreasing,
            ``times[0] = 0``.
        duration: ``times[-1]``, s.
        limits: the limits used.
    """

    def __init__(self, waypoints: np.ndarray, limits: TrajectoryLimits) -> None:
        q = np.array(waypoints, dtype=float)
        if q.ndim != 3 or q.shape[-1] != 4 or len(q) < 1:
            raise ValueError(f"waypoints must have shape (M >= 1, N, 4), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("waypoints contain non-finite values")
        self.waypoints = q
        self.limits = limits
        lim = limits
        r = lim.v_max / lim.yaw_rate_max
        dp = np.diff(q[..., :3], axis=0)  # (K, N, 3)
        dy = wrap_angle(np.diff(q[..., 3], axis=0))  # (K, N)
        lp = np.linalg.norm(dp, axis=-1).max(-1) if len(dp) else np.zeros(0)
        ly = np.abs(dy).max(-1) if len(dy) else np.zeros(0)
        ell = np.maximum(lp, r * ly)
        moving = np.nonzero(ell > 0)[0]
        self._seg = moving  # index k of each moving segment
        self._dp, self._dy = dp, dy
        ell_m = ell[moving]
        n_seg = len(moving)
        # Acceleration limit of each moving segment (in s units).
        acc = np.full(n_seg, lim.a_max)
        if lim.yaw_acc_max is not None:
            with np.errstate(divide="ignore"):
                acc = np.minimum(
                    acc, np.where(ly[moving] > 0, lim.yaw_acc_max * ell_m / ly[moving], np.inf)
                )
        # Unit displacements u^k (N, 4) and the knot caps.
        unit = (
            np.concatenate([dp[moving], r * dy[moving][..., None]], axis=-1) / ell_m[:, None, None]
        )
        cap = np.full(n_seg + 1, lim.v_max)
        cap[0] = cap[-1] = 0.0
        if n_seg > 1:
            jump = np.linalg.norm(unit[1:] - unit[:-1], axis=-1).max(-1)  # (n_seg - 1,)
            with np.errstate(divide="ignore"):
                cj = np.where(jump > 1e-9, lim.corner_jump / np.maximum(jump, 1e-300), np.inf)
            cap[1:-1] = np.minimum(cap[1:-1], cj)
        # Forward / backward passes.
        u = cap.copy()
        for j in range(n_seg):
            u[j + 1] = min(u[j + 1], math.sqrt(u[j] ** 2 + 2 * acc[j] * ell_m[j]))
        for j in range(n_seg - 1, -1, -1):
            u[j] = min(u[j], math.sqrt(u[j + 1] ** 2 + 2 * acc[j] * ell_m[j]))
        u0, u1 = u[:-1], u[1:]
        vp = np.minimum(lim.v_max, np.sqrt(acc * ell_m + 0.5 * (u0**2 + u1**2)))
        vp = np.maximum(vp, np.maximum(u0, u1))
        ta = (vp - u0) / acc
        td = (vp - u1) / acc
        da = (vp**2 - u0**2) / (2 * acc)
        dd = (vp**2 - u1**2) / (2 * acc)
        dc = np.maximum(ell_m - da - dd, 0.0)
        tc = np.where(vp > 0, dc / np.where(vp > 0, vp, 1.0), 0.0)
        dur = ta + tc + td
        self._u0, self._vp, self._u1, self._acc = u0, vp, u1, acc
        self._ta, self._tc, self._td, self._ell = ta, tc, td, ell_m
        self._unit = unit
        self._r = r
        seg_dur = np.zeros(len(dp))
        seg_dur[moving] = dur
        self.times = np.concatenate([[0.0], np.cumsum(seg_dur)])
        self.duration = float(self.times[-1])
        self._t0 = self.times[moving] if n_seg else np.zeros(0)

    # -- evaluation ---------------------------------------------------------------------

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Moving-segment index, travelled ``s`` within it and ``w = ds/dt`` at times ``t``."""
        n_seg = len(self._seg)
        j = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, max(n_seg - 1, 0))
        tau = np.clip(t - self._t0[j], 0.0, None)
        u0, vp, a = self._u0[j], self._vp[j], self._acc[j]
        ta, tc, td = self._ta[j], self._tc[j], self._td[j]
        tau = np.minimum(tau, ta + tc + td)
        t1 = np.minimum(tau, ta)
        s = u0 * t1 + 0.5 * a * t1**2
        w = u0 + a * t1
        t2 = np.clip(tau - ta, 0.0, tc)
        s = s + vp * t2
        t3 = np.clip(tau - ta - tc, 0.0, td)
        s = s + vp * t3 - 0.5 * a * t3**2
        w = np.where(tau > ta, np.where(tau > ta + tc, vp - a * t3, vp), w)
        s = np.minimum(s, self._ell[j])
        return j, s, w

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Fleet configuration at time(s) ``t`` (clamped to ``[0, duration]``).

        Args:
            t: scalar or ``(T,)`` s.

        Returns:
            ``(N, 4)`` for a scalar, ``(T, N, 4)`` for an array; yaw in ``[-pi, pi)``.
        """
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        if len(self._seg) == 0:
            out = np.repeat(self.waypoints[:1], len(ts), axis=0)
        else:
            j, s, _ = self._locate(ts)
            k = self._seg[j]
            frac = (s / self._ell[j])[:, None]
            out = np.empty((len(ts),) + self.waypoints.shape[1:])
            out[..., :3] = self.waypoints[k, :, :3] + frac[..., None] * self._dp[k]
            out[..., 3] = wrap_angle(self.waypoints[k, :, 3] + frac * self._dy[k])
        return out[0] if np.ndim(t) == 0 else out

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Velocities at time(s) ``t``: ``(..., N, 4)`` with ``vx, vy, vz`` (m/s), yaw rate (rad/s).

        At a waypoint the velocity of the segment that starts there is returned.
        """
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        n = self.waypoints.shape[1]
        if len(self._seg) == 0:
            out = np.zeros((len(ts), n, 4))
        else:
            j, _, w = self._locate(ts)
            out = self._unit[j] * w[:, None, None]
            out[..., 3] /= self._r
        return out[0] if np.ndim(t) == 0 else out

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Sample the trajectory every ``dt`` seconds, ending exactly at ``duration``.

        Args:
            dt: s, > 0.

        Returns:
            ``(times (T,), q (T, N, 4))``.
        """
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} must be > 0")
        n = int(math.floor(self.duration / dt + 1e-9))
        ts = np.arange(n + 1) * dt
        if ts[-1] < self.duration - 1e-12:
            ts = np.append(ts, self.duration)
        return ts, self.at(ts)


def time_parameterise(
    path: np.ndarray,
    limits: TrajectoryLimits | None = None,
    **kwargs: float,
) -> Trajectory:
    """Time-parameterise ``path`` (``(M, N, 4)``) under ``limits`` (or keyword overrides).

    Example:
        >>> traj = time_parameterise(path, v_max=1.0, a_max=1.0)   # doctest: +SKIP
        >>> times, q = traj.sample(0.05)                            # doctest: +SKIP
    """
    if limits is None:
        limits = TrajectoryLimits(**kwargs)
    elif kwargs:
        raise TypeError("give either limits or keyword limits, not both")
    return Trajectory(path, limits)
