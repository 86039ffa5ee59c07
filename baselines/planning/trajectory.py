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
import time
from dataclasses import dataclass

import numpy as np

from baselines.planning.defaults import RESOLUTION
from baselines.planning.space import wrap_angle

__all__ = [
    "TrajectoryLimits",
    "Trajectory",
    "BlendedTrajectory",
    "time_parameterise",
    "blended_trajectory",
]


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

    def acceleration(self, t: float | np.ndarray) -> np.ndarray:
        """Accelerations at time(s) ``t``: ``(..., N, 4)`` m/s^2 and rad/s^2.

        Piecewise constant; at a stop corner the velocity changes direction through zero.
        """
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        n = self.waypoints.shape[1]
        if len(self._seg) == 0:
            out = np.zeros((len(ts), n, 4))
        else:
            j, _, _ = self._locate(ts)
            tau = np.clip(ts - self._t0[j], 0.0, None)
            ta, tc = self._ta[j], self._tc[j]
            sdd = np.where(tau < ta, self._acc[j], np.where(tau < ta + tc, 0.0, -self._acc[j]))
            sdd = np.where(tau >= ta + tc + self._td[j], 0.0, sdd)
            out = self._unit[j] * sdd[:, None, None]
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


# ----------------------------------------------------------------------------- blended


class TrajectoryTimeout(TimeoutError):
    """A :class:`BlendedTrajectory` given a ``deadline`` ran past it (the caller falls back to
    :func:`time_parameterise`, which stops at every waypoint and checks nothing)."""


class BlendedTrajectory:
    """A synchronised fleet trajectory with continuous velocity: corner blends + optimal time law.

    Geometry: the path is lifted to one vector ``X`` of all robots' coordinates (the ``3N``
    positions and ``r`` times the ``N`` unwrapped yaws, ``r = v_max / yaw_rate_max`` m/rad, so a
    yaw turn weighs like the motion it takes as long as). Every bent corner ``W`` is cut by a
    quadratic Bezier from ``A = W - d u_in`` to ``B = W + d u_out`` (``d`` at most
    ``blend_fraction`` of the shorter neighbouring segment, so blends never overlap), which is
    tangent to both segments and, parameterised over length ``2 d``, has the same unit
    derivative at its ends as the lines: the velocity is continuous. Every blend is re-checked
    with ``is_valid`` at a spacing below the checking resolution; an invalid one is halved (up
    to ``max_halvings`` times) and otherwise dropped, and the fleet stops at that corner.

    Time law: the classical numerical time-optimal parameterisation along the path (phase
    plane, forward/backward passes over ``x = (ds/dt)^2`` on a grid of step ``grid_step``),
    one scalar law for the whole fleet (all robots synchronised), under each robot's speed
    ``|p_i'| s' <= v_max``, acceleration ``|p_i'| |s''| + |p_i''| s'^2 <= a_max`` (a
    conservative bound of ``|p_i' s'' + p_i'' s'^2|``) and the same pair for yaw; ``s''`` is
    constant between grid points. The result is then verified analytically at five points of
    every grid interval and uniformly slowed down (time scaled by ``info["time_scale"]`` >= 1)
    if the grid made any limit overshoot, so the limits hold exactly there.

    Attributes:
        waypoints: the geometric path ``(M, N, 4)`` (repeated waypoints removed).
        times: ``(M,)`` s: when the fleet is at waypoint ``k``, or at the middle of its blend.
        duration: s.
        limits: the limits used.
        info: ``blends`` (corners blended), ``stops`` (bent corners not blended),
            ``halvings``, ``time_scale``, ``grid_points``.
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        limits: TrajectoryLimits,
        is_valid=None,
        *,
        resolution: float = RESOLUTION,
        blend_fraction: float = 0.5,
        max_halvings: int = 4,
        grid_step: float = 0.02,
        deadline: float | None = None,
    ) -> None:
        self._deadline = deadline
        q = np.array(waypoints, dtype=float)
        if q.ndim != 3 or q.shape[-1] != 4 or len(q) < 1:
            raise ValueError(f"waypoints must have shape (M >= 1, N, 4), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("waypoints contain non-finite values")
        if not 0 < blend_fraction <= 0.5:
            raise ValueError(f"blend_fraction = {blend_fraction!r} must be in (0, 0.5]")
        if not grid_step > 0:
            raise ValueError(f"grid_step = {grid_step!r} must be > 0")
        self.limits = lim = limits
        self.n_robots = n = q.shape[1]
        self._r = lim.v_max / lim.yaw_rate_max
        self._yaw_acc = (
            lim.yaw_acc_max
            if lim.yaw_acc_max is not None
            else lim.a_max * lim.yaw_rate_max / lim.v_max
        )
        # Unwrap yaw along the path (shortest arcs, as the local paths turn), drop repeats.
        q[:, :, 3] = q[0, :, 3] + np.concatenate(
            [np.zeros((1, n)), np.cumsum(wrap_angle(np.diff(q[:, :, 3], axis=0)), axis=0)]
        )
        x = self._lift(q)
        keep = np.ones(len(q), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(x, axis=0), axis=1) > 1e-12
        q, x = q[keep], x[keep]
        self.waypoints = q.copy()
        self.waypoints[:, :, 3] = wrap_angle(q[:, :, 3])
        self.info: dict = {"blends": 0, "stops": 0, "halvings": 0, "time_scale": 1.0}
        if len(x) == 1:
            self._static(q)
            return
        seg = np.diff(x, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        unit = seg / seg_len[:, None]
        d = self._blend_sizes(x, unit, seg_len, is_valid, resolution, blend_fraction, max_halvings)
        self._check_time("building the time law")
        self._build(x, unit, seg_len, d, grid_step)

    def _check_time(self, doing: str) -> None:
        if self._deadline is not None and time.perf_counter() > self._deadline:
            raise TrajectoryTimeout(f"no time left for {doing}")

    # -- geometry -------------------------------------------------------------------------

    def _lift(self, q: np.ndarray) -> np.ndarray:
        """``(..., N, 4)`` -> ``(..., 4N)``: positions then ``r`` * yaw."""
        return np.concatenate(
            [q[..., :3].reshape(q.shape[:-2] + (-1,)), self._r * q[..., 3]], axis=-1
        )

    def _drop(self, x: np.ndarray) -> np.ndarray:
        """``(..., 4N)`` -> ``(..., N, 4)`` (yaw unwrapped)."""
        n = self.n_robots
        out = np.empty(x.shape[:-1] + (n, 4))
        out[..., :3] = x[..., : 3 * n].reshape(x.shape[:-1] + (n, 3))
        out[..., 3] = x[..., 3 * n :] / self._r
        return out

    @staticmethod
    def _bezier(a, w, b, sig: np.ndarray) -> np.ndarray:
        s = sig[:, None]
        return (1 - s) ** 2 * a + 2 * s * (1 - s) * w + s**2 * b

    def _blend_sizes(self, x, unit, seg_len, is_valid, resolution, fraction, halvings):
        """Blend size ``d`` of every interior waypoint (0: straight through or stop)."""
        m = len(x)
        d = np.zeros(m)
        if m < 3:
            return d
        bent = np.linalg.norm(unit[1:] - unit[:-1], axis=1) > 1e-9
        k_bent = np.flatnonzero(bent) + 1
        d[k_bent] = fraction * np.minimum(seg_len[k_bent - 1], seg_len[k_bent])
        todo = k_bent
        for _ in range(halvings + 1):
            if is_valid is None or len(todo) == 0:
                break
            self._check_time("checking the corner blends")
            chunks, owners = [], []
            for k in todo:
                a, w, b = x[k] - d[k] * unit[k - 1], x[k], x[k] + d[k] * unit[k]
                # 2 d bounds the Bezier's length in X, which bounds any robot's motion.
                n_pts = max(3, math.ceil(2 * d[k] / (0.5 * resolution)) + 1)
                chunks.append(self._bezier(a, w, b, np.linspace(0, 1, n_pts)))
                owners.append(np.full(n_pts, k))
            ok = np.asarray(is_valid(self._drop(np.concatenate(chunks))), dtype=bool)
            owners = np.concatenate(owners)
            bad = np.unique(owners[~ok])
            if len(bad) == 0:
                todo = bad
                break
            d[bad] *= 0.5
            self.info["halvings"] += len(bad)
            todo = bad
        if is_valid is not None and len(todo):
            d[todo] = 0.0  # still invalid after the halvings: stop at these corners
        self.info["blends"] = int(np.sum(d > 0))
        self.info["stops"] = int(len(k_bent) - np.sum(d[k_bent] > 0))
        return d

    def _build(self, x, unit, seg_len, d, h) -> None:
        """Pieces (quadratics in the local arc parameter), the grid and the time law."""
        lim = self.limits
        m = len(x)
        c0, c1, c2, ell, stop_after = [], [], [], [], []
        apex = np.zeros(m)  # s at waypoint k (or its blend's middle)
        s_acc = 0.0
        for k in range(m - 1):
            a = x[k] + d[k] * unit[k]
            b = x[k + 1] - d[k + 1] * unit[k]
            length = float(np.linalg.norm(b - a))
            if length > 1e-12:
                c0.append(a), c1.append(unit[k]), c2.append(np.zeros_like(a)), ell.append(length)
                stop_after.append(False)
                s_acc += length
            if k + 1 < m - 1:
                bent = np.linalg.norm(unit[k + 1] - unit[k]) > 1e-9
                if d[k + 1] > 0:
                    lb = 2 * d[k + 1]
                    w = x[k + 1]
                    c0.append(b)
                    c1.append(2 * (w - b) / lb)
                    c2.append((b - 2 * w + (w + d[k + 1] * unit[k + 1])) / lb**2)
                    ell.append(lb)
                    stop_after.append(False)
                    apex[k + 1] = s_acc + d[k + 1]
                    s_acc += lb
                else:
                    apex[k + 1] = s_acc
                    if bent and stop_after:
                        stop_after[-1] = True
        apex[-1] = s_acc
        c0, c1, c2, ell = map(np.array, (c0, c1, c2, ell))
        s0 = np.concatenate([[0.0], np.cumsum(ell)[:-1]])
        self._c0, self._c1, self._c2, self._s0, self._ell = c0, c1, c2, s0, ell
        # Grid: every piece's own points, both ends included (junctions appear twice, zero gap).
        grids, stops = [], []
        for j in range(len(ell)):
            n_int = max(8 if np.any(c2[j]) else 1, math.ceil(ell[j] / h))
            if (j == 0 or stop_after[j - 1]) and (j == len(ell) - 1 or stop_after[j]):
                n_int = max(n_int, 2)  # at rest at both ends: one interval would have no speed
            g = s0[j] + np.linspace(0.0, ell[j], n_int + 1)
            grids.append(np.stack([g, np.full(len(g), j)], axis=1))
            st = np.zeros(len(g), dtype=bool)
            if stop_after[j]:
                st[-1] = True
            if j > 0 and stop_after[j - 1]:
                st[0] = True
            stops.append(st)
        grid = np.concatenate(grids)
        s_grid, piece = grid[:, 0], grid[:, 1].astype(int)
        stop = np.concatenate(stops)
        sig = s_grid - s0[piece]
        d1 = c1[piece] + 2 * c2[piece] * sig[:, None]
        d2 = 2 * c2[piece]
        n = self.n_robots
        vp, ap, vy, ay = self._robot_norms(d1, d2, n)
        with np.errstate(divide="ignore"):
            xmax = np.minimum.reduce(
                [
                    np.min(np.where(vp > 0, lim.v_max**2 / vp**2, np.inf), axis=1),
                    np.min(np.where(vy > 0, lim.yaw_rate_max**2 / vy**2, np.inf), axis=1),
                    np.min(np.where(ap > 0, lim.a_max / ap, np.inf), axis=1),
                    np.min(np.where(ay > 0, self._yaw_acc / ay, np.inf), axis=1),
                ]
            )
        xmax[0] = xmax[-1] = 0.0
        xmax[stop] = 0.0

        def acc_bound(i: int, xv: float) -> float:
            """Largest |s''| at grid point ``i`` with ``s'^2 = xv``."""
            with np.errstate(divide="ignore", invalid="ignore"):
                cand = np.concatenate(
                    [
                        np.where(vp[i] > 0, (lim.a_max - ap[i] * xv) / vp[i], np.inf),
                        np.where(vy[i] > 0, (self._yaw_acc - ay[i] * xv) / vy[i], np.inf),
                    ]
                )
            return max(0.0, float(np.min(cand)))

        ds = np.diff(s_grid)
        xs = xmax.copy()
        for i in range(len(ds)):
            xs[i + 1] = min(xs[i + 1], xs[i] + 2 * ds[i] * acc_bound(i, xs[i]))
        for i in range(len(ds) - 1, -1, -1):
            xs[i] = min(xs[i], xs[i + 1] + 2 * ds[i] * acc_bound(i + 1, xs[i + 1]))
        xs = np.maximum(xs, 0.0)
        sd = np.sqrt(xs)
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(ds > 0, 2 * ds / (sd[:-1] + sd[1:]), 0.0)
            sdd = np.where(ds > 0, (xs[1:] - xs[:-1]) / (2 * ds), 0.0)
        if not np.all(np.isfinite(dt)):
            raise ValueError("time parameterisation failed: zero speed inside a segment")
        self._s_grid, self._piece, self._sd, self._sdd, self._dt = s_grid, piece, sd, sdd, dt
        self._check_time("checking the limits")
        self._verify_and_scale()
        self._t_grid = np.concatenate([[0.0], np.cumsum(self._dt)])
        self.duration = float(self._t_grid[-1])
        self.info["grid_points"] = int(len(s_grid))
        self.times = self._time_at_s(apex)
        self.times[0], self.times[-1] = 0.0, self.duration

    @staticmethod
    def _robot_norms(d1: np.ndarray, d2: np.ndarray, n: int):
        """Per-robot ``|p'|, |p''|, |yaw'|, |yaw''|`` from X-derivatives ``(..., 4N)``."""
        sh = d1.shape[:-1]
        vp = np.linalg.norm(d1[..., : 3 * n].reshape(sh + (n, 3)), axis=-1)
        ap = np.linalg.norm(d2[..., : 3 * n].reshape(sh + (n, 3)), axis=-1)
        return vp, ap, np.abs(d1[..., 3 * n :]), np.abs(d2[..., 3 * n :])

    def _verify_and_scale(self) -> None:
        """Check the limits analytically inside every interval; slow down uniformly if over."""
        lim = self.limits
        fr = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
        tau = self._dt[:, None] * fr[None, :]  # (I, 5)
        s = self._s_grid[:-1, None] + self._sd[:-1, None] * tau + 0.5 * self._sdd[:, None] * tau**2
        sdot = self._sd[:-1, None] + self._sdd[:, None] * tau
        _, v, a = self._eval_x(
            s.ravel(),
            sdot.ravel(),
            np.repeat(self._sdd, len(fr)),
            np.repeat(self._piece[:-1], len(fr)),
        )
        n = self.n_robots
        vp, ap, vy, ay = self._robot_norms(v, a, n)
        ratio = max(
            float(np.max(vp, initial=0.0)) / lim.v_max,
            float(np.max(vy, initial=0.0)) / lim.yaw_rate_max,
            math.sqrt(float(np.max(ap, initial=0.0)) / lim.a_max),
            math.sqrt(float(np.max(ay, initial=0.0)) / self._yaw_acc),
        )
        if ratio > 1.0:
            c = ratio * (1.0 + 1e-9)
            self._dt = self._dt * c
            self._sd = self._sd / c
            self._sdd = self._sdd / c**2
            self.info["time_scale"] = c

    def _eval_x(self, s: np.ndarray, sdot: np.ndarray, sddot: np.ndarray, j: np.ndarray):
        """``X``, ``dX/dt`` and ``d2X/dt2`` on pieces ``j`` at arc parameters ``s`` with ``s'``,
        ``s''`` (the piece of the grid interval, so a junction is seen from its own side)."""
        sig = np.clip(s - self._s0[j], 0.0, self._ell[j])[:, None]
        c1, c2 = self._c1[j], self._c2[j]
        xq = self._c0[j] + c1 * sig + c2 * sig**2
        d1 = c1 + 2 * c2 * sig
        v = d1 * sdot[:, None]
        a = d1 * sddot[:, None] + 2 * c2 * (sdot**2)[:, None]
        return xq, v, a

    def _time_at_s(self, s_vals: np.ndarray) -> np.ndarray:
        """Inverse of the time law on the grid (exact within an interval)."""
        i = np.clip(np.searchsorted(self._s_grid, s_vals, side="right") - 1, 0, len(self._dt) - 1)
        ds = s_vals - self._s_grid[i]
        sd, sdd = self._sd[i], self._sdd[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = np.sqrt(np.maximum(sd**2 + 2 * sdd * ds, 0.0))
            tau = np.where(np.abs(sdd) > 1e-12, (disc - sd) / sdd, ds / np.where(sd > 0, sd, 1.0))
        return self._t_grid[i] + np.clip(np.nan_to_num(tau), 0.0, self._dt[i])

    def _static(self, q: np.ndarray) -> None:
        self._t_grid = np.zeros(1)
        self.duration = 0.0
        self.times = np.zeros(1)
        self.info["grid_points"] = 1

    # -- evaluation ---------------------------------------------------------------------

    def _state(self, t):
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        if self.duration == 0.0:
            z = np.zeros((len(ts), 4 * self.n_robots))
            return ts, self._lift(self.waypoints[:1])[[0] * len(ts)], z, z
        i = np.clip(np.searchsorted(self._t_grid, ts, side="right") - 1, 0, len(self._dt) - 1)
        tau = np.clip(ts - self._t_grid[i], 0.0, self._dt[i])
        s = self._s_grid[i] + self._sd[i] * tau + 0.5 * self._sdd[i] * tau**2
        s = np.minimum(s, self._s_grid[i + 1])
        sdot = np.maximum(self._sd[i] + self._sdd[i] * tau, 0.0)
        xq, v, a = self._eval_x(s, sdot, self._sdd[i], self._piece[i])
        return ts, xq, v, a

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Fleet configuration at time(s) ``t`` (clamped to ``[0, duration]``): ``(N, 4)`` or
        ``(T, N, 4)``, yaw in ``[-pi, pi)``; ``at(duration)`` is the last waypoint exactly."""
        ts, xq, _, _ = self._state(t)
        out = self._drop(xq)
        out[..., 3] = wrap_angle(out[..., 3])
        out[ts >= self.duration] = self.waypoints[-1]
        out[ts <= 0.0] = self.waypoints[0]
        return out[0] if np.ndim(t) == 0 else out

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Velocities ``(..., N, 4)``: ``vx, vy, vz`` m/s and yaw rate rad/s (continuous)."""
        _, _, v, _ = self._state(t)
        out = self._drop(v)
        return out[0] if np.ndim(t) == 0 else out

    def acceleration(self, t: float | np.ndarray) -> np.ndarray:
        """Accelerations ``(..., N, 4)``: m/s^2 and rad/s^2 (piecewise continuous)."""
        _, _, _, a = self._state(t)
        out = self._drop(a)
        return out[0] if np.ndim(t) == 0 else out

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Sample every ``dt`` s, ending exactly at ``duration``: ``(times (T,), q (T, N, 4))``."""
        return Trajectory.sample(self, dt)


def blended_trajectory(
    path: np.ndarray,
    limits: TrajectoryLimits | None = None,
    is_valid=None,
    **kwargs,
) -> BlendedTrajectory:
    """A continuous-velocity trajectory along ``path`` (``(M, N, 4)``); see
    :class:`BlendedTrajectory`.

    Args:
        path: the geometric path; its local paths are assumed valid.
        limits: motion limits (default :class:`TrajectoryLimits`).
        is_valid: ``is_valid(q (B, N, 4)) -> (B,) bool`` re-checks every corner blend (the
            planner's ``checker.is_valid_batch``); ``None`` blends unchecked.
        kwargs: ``resolution``, ``blend_fraction``, ``max_halvings``, ``grid_step``,
            ``deadline`` (a ``time.perf_counter()`` value: past it, :class:`TrajectoryTimeout`).
    """
    return BlendedTrajectory(
        path, limits if limits is not None else TrajectoryLimits(), is_valid, **kwargs
    )
