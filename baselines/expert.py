"""The planner as an expert policy in the GCM environments.

A **privileged** expert: it reads the environment's true state (``env.unwrapped.sim``: the
scenario, the fleet configuration and velocities, the dynamics' limits and ``dt``), not the
observation. At :meth:`ExpertPolicy.reset` it plans from the fleet's actual configuration to the
goal with the planner pipeline (:func:`baselines.pipeline.run_pipeline`: T-RRT, NEB,
shortcutting, time parameterisation under the env's own speed, acceleration and yaw-rate limits,
scaled by ``ExpertConfig.limit_fraction`` so that the feedback has headroom), then tracks the
trajectory every step:

* holonomic robots (``kinematic3d``, planar ``holonomic``): the commanded velocity is the
  reference velocity at the end of the step plus a position correction
  ``k_p * (p_ref(t + dt) - p_predicted)``, where ``p_predicted`` is where the robot would be
  under the feed-forward command alone; the yaw rate the same way;
* differential drive: the point ``P`` a ``lookahead`` ahead of the axle moves like a
  holonomic point for any forward speed and yaw rate (the classic feedback linearisation of the
  unicycle), so ``P`` is driven onto the robot's reference position with the holonomic law and
  the command mapped back exactly: ``v = u . h``, ``w = u . h_perp / lookahead`` with ``h`` the
  heading. The robot turns where its path bends and may drive backwards. The reference clock
  slows down, and stops, while a robot lags (from 3/8 to 3/4 of ``replan_error``), so the fleet
  waits for a robot that turns and stays synchronised.

Commands are scaled to the env's action in [-1, 1]. The expert replans from the current state
when the largest position error exceeds ``replan_error`` or when a plan failed (then it holds
still and tries again with a new seed and the ``fallback_overrides`` of the planner, a gentler
transition test with a larger budget), at most ``max_plans`` plans an episode; after the
trajectory's end it servoes each robot onto its goal position.

Every random choice comes from the seed given to :meth:`ExpertPolicy.reset` (plan ``k`` of an
episode uses ``SeedSequence([seed, k])``), and the planner runs on iteration budgets by default,
so the same seed gives the same episode on any machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from baselines.pipeline import PipelineConfig, build_problem, run_pipeline
from baselines.space import wrap_angle
from baselines.trajectory import Trajectory, TrajectoryLimits

__all__ = ["ExpertConfig", "ExpertPolicy", "env_limits"]


@dataclass(frozen=True)
class ExpertConfig:
    """Parameters of the planner expert.

    Attributes:
        pipeline: the planner pipeline's settings (planner, budgets, NEB sweeps, shortcutting,
            margin). Its ``limits`` are replaced by the env's, times ``limit_fraction``. The
            default budgets are iterations (deterministic), with no wall-clock limit.
        fallback_overrides, fallback_iterations: after a failed plan, the next plans use these
            T-RRT settings and iteration budget. The default is a gentler cooling of the
            transition test (the temperature falls with climbs measured against the whole cost
            range, at least 100), which crosses cost barriers between cheap start and goal
            formations (``warehouse``, see docs/results.md) at the price of costlier raw paths.
        limit_fraction: fraction of the env's speed, acceleration and yaw-rate limits the
            trajectory may use (the rest is the tracker's headroom).
        k_p: position gain, 1/s. k_yaw: yaw gain, 1/s.
        k_x, k_y: unicycle gains (1/s and 1/m^2).
        replan_error: largest robot position error before replanning, m.
        max_plans: plans per episode at most (the first included).
        hold_speed: speed cap of the final servo onto the goal, m/s.
        lookahead: differential drive: distance of the tracked point ahead of the axle, m.
    """

    pipeline: PipelineConfig = field(
        default_factory=lambda: PipelineConfig(time_limit=None, max_iterations=50_000)
    )
    fallback_overrides: Mapping[str, Any] = field(
        default_factory=lambda: {"range_fraction": 1.0, "min_cost_range": 100.0}
    )
    fallback_iterations: int = 300_000
    limit_fraction: float = 0.8
    k_p: float = 2.0
    k_yaw: float = 2.0
    k_x: float = 2.0
    k_y: float = 4.0
    replan_error: float = 0.2
    max_plans: int = 4
    hold_speed: float = 0.3
    lookahead: float = 0.1

    def __post_init__(self) -> None:
        if not 0 < self.limit_fraction <= 1:
            raise ValueError(f"limit_fraction = {self.limit_fraction!r} must be in (0, 1]")
        for name in ("k_p", "k_yaw", "k_x", "k_y", "replan_error", "hold_speed", "lookahead"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ExpertConfig.{name} = {v!r} must be finite and > 0")
        if self.fallback_iterations < 1:
            raise ValueError("ExpertConfig.fallback_iterations must be >= 1")
        if self.max_plans < 1:
            raise ValueError(f"ExpertConfig.max_plans = {self.max_plans!r} must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def env_limits(dynamics: Any, fraction: float = 1.0) -> TrajectoryLimits:
    """The trajectory limits of an env's dynamics (``kinematic3d`` or ``planar``), scaled."""
    yaw_acc = getattr(dynamics, "yaw_acc_max", None)
    if yaw_acc is None:
        yaw_acc = getattr(dynamics, "yaw_accel_max", None)
    return TrajectoryLimits(
        v_max=fraction * float(dynamics.v_max),
        a_max=fraction * float(dynamics.a_max),
        yaw_rate_max=fraction * float(dynamics.yaw_rate_max),
        yaw_acc_max=None if yaw_acc is None else fraction * float(yaw_acc),
    )


class ExpertPolicy:
    """The planner pipeline as a policy: ``reset(env, seed)`` after ``env.reset``, then ``act``.

    Works on every GCM env (Gymnasium or PettingZoo, any registered id, any scenario file): it
    needs ``env.unwrapped.sim`` (a :class:`gcm_env.envs.common.FleetSim`).

    Attributes (after :meth:`reset`): ``trajectory`` (the one being tracked, or None),
    ``plans`` (plans made this episode), ``planning_s`` (planning time this episode, s),
    ``plan_stats`` (the pipeline statistics of each plan).
    """

    def __init__(self, config: ExpertConfig | None = None) -> None:
        self.config = config if config is not None else ExpertConfig()
        self._problem = None
        self._problem_key: Any = None
        self._sim = None
        self.trajectory: Trajectory | None = None
        self.plans = 0
        self.planning_s = 0.0
        self.plan_stats: list[dict] = []

    # ------------------------------------------------------------------ episode

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Plan for the episode ``env`` has just been reset into (``seed``: the planner's)."""
        sim = getattr(getattr(env, "unwrapped", env), "sim", None)
        if sim is None or sim.state is None:
            raise ValueError("ExpertPolicy.reset needs a GCM env that has been reset (env.sim)")
        self._sim = sim
        self._seed = 0 if seed is None else int(seed)
        self._dt = float(sim.dynamics.dt)
        self._diff_drive = getattr(sim.dynamics, "drive", "holonomic") == "diff_drive"
        self._limits = env_limits(sim.dynamics, self.config.limit_fraction)
        self._cmd_scale = env_limits(sim.dynamics)
        self.plans = 0
        self._failed_plans = 0
        self.planning_s = 0.0
        self.plan_stats = []
        self.trajectory = None
        self._t = 0.0
        self._plan()

    def _get_problem(self):
        scenario = self._sim.scenario
        key = (id(scenario), self.config.pipeline.margin, self.config.pipeline.resolution)
        if key != self._problem_key:
            self._problem = build_problem(
                scenario,
                margin=self.config.pipeline.margin,
                resolution=self.config.pipeline.resolution,
            )
            self._problem_key = key
        return self._problem

    def _plan(self) -> None:
        """Plan from the fleet's current configuration; on failure keep ``trajectory`` None."""
        t0 = time.perf_counter()
        sim = self._sim
        cfg = replace(self.config.pipeline, limits=self._limits)
        if self._failed_plans:
            cfg = replace(
                cfg,
                max_iterations=self.config.fallback_iterations,
                planner_overrides={**cfg.planner_overrides, **self.config.fallback_overrides},
            )
        seed = np.random.SeedSequence([self._seed, self.plans])
        self.plans += 1
        result = run_pipeline(self._get_problem(), cfg, start=sim.state.q.copy(), seed=seed)
        self.plan_stats.append({"solved": result.solved, "failure": result.failure, **result.stats})
        traj = result.trajectory if result.solved else None
        self._failed_plans += traj is None
        self.trajectory = traj
        self._t = 0.0
        self.planning_s += time.perf_counter() - t0

    # ------------------------------------------------------------------ control

    def act(self, obs: Any = None) -> np.ndarray:
        """The action for the current step (flat, ``(N * action_dim,)``, float32 in [-1, 1])."""
        sim = self._sim
        if sim is None:
            raise RuntimeError("call ExpertPolicy.reset(env, seed) after env.reset()")
        q = sim.state.q
        if self.trajectory is not None:
            p_ref = self.trajectory.at(self._t)
            err = np.linalg.norm(p_ref[:, :3] - q[:, :3], axis=-1).max()
            if err > self.config.replan_error and self.plans < self.config.max_plans:
                self._plan()
        elif self.plans < self.config.max_plans:
            self._plan()
        if self.trajectory is None:  # no plan: hold still
            cmd = np.zeros((sim.n_robots, sim.action_dim))
            self._t += self._dt
        elif self._diff_drive:
            cmd, rate = self._unicycle()
            self._t += rate * self._dt
        else:
            cmd = self._holonomic()
            self._t += self._dt
        return np.clip(cmd, -1.0, 1.0).astype(np.float32).reshape(-1)

    def _reference(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """Reference configuration and velocity at the end of this step; past the end or not."""
        t1 = self._t + self._dt
        traj = self.trajectory
        return traj.at(t1), traj.velocity(t1), t1 > traj.duration

    def _holonomic(self) -> np.ndarray:
        sim, cfg, dt = self._sim, self.config, self._dt
        q, v, w = sim.state.q, sim.state.velocity, sim.state.yaw_rate
        q_ref, v_ref, done = self._reference()
        if done:  # servo onto the goal positions
            goal = self.trajectory.waypoints[-1]
            vc = cfg.k_p * (goal[:, :3] - q[:, :3])
            speed = np.linalg.norm(vc, axis=-1, keepdims=True)
            vc *= np.minimum(1.0, cfg.hold_speed / np.maximum(speed, 1e-12))
            wc = np.zeros(len(q))
        else:
            vff = v_ref[:, :3]
            p_pred = q[:, :3] + 0.5 * dt * (v + vff)
            vc = vff + cfg.k_p * (q_ref[:, :3] - p_pred)
            y_pred = q[:, 3] + 0.5 * dt * (w + v_ref[:, 3])
            wc = v_ref[:, 3] + cfg.k_yaw * wrap_angle(q_ref[:, 3] - y_pred)
        lim = self._cmd_scale
        if sim.action_dim == 4:  # kinematic3d: vx, vy, vz, yaw rate
            return np.column_stack([vc / lim.v_max, wc / lim.yaw_rate_max])
        return np.column_stack([vc[:, :2] / lim.v_max, wc / lim.yaw_rate_max])  # planar

    def _unicycle(self) -> tuple[np.ndarray, float]:
        """Off-axis point tracker; returns (command, clock rate).

        The point ``P = p + l (cos yaw, sin yaw)`` ahead of the axle moves as a holonomic point
        for any (v, w), so its velocity is commanded as the holonomic tracker would and mapped
        back exactly; the robot's centre then follows the path within about ``l``.
        """
        sim, cfg = self._sim, self.config
        q, vel = sim.state.q, sim.state.velocity
        q_ref, v_ref, done = self._reference()
        ell = cfg.lookahead
        th = q[:, 3]
        c, s = np.cos(th), np.sin(th)
        point = q[:, :2] + ell * np.column_stack([c, s])
        if done:
            q_ref = self.trajectory.waypoints[-1]
            v_ref = np.zeros_like(v_ref)
        err = q_ref[:, :2] - point
        lag = float(np.linalg.norm(q_ref[:, :2] - q[:, :2], axis=-1).max())
        stop_lag = 0.75 * cfg.replan_error
        rate = 1.0 if done else float(np.clip((stop_lag - lag) / (0.5 * stop_lag), 0.0, 1.0))
        u = rate * v_ref[:, :2] + cfg.k_p * err
        if done:
            speed = np.linalg.norm(u, axis=-1, keepdims=True)
            u *= np.minimum(1.0, cfg.hold_speed / np.maximum(speed, 1e-12))
        del vel
        v = c * u[:, 0] + s * u[:, 1]
        w = (-s * u[:, 0] + c * u[:, 1]) / ell
        lim = self._cmd_scale
        return np.column_stack([v / lim.v_max, w / lim.yaw_rate_max]), rate
