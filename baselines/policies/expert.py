"""The planner as an expert policy in the GCM environments.

A **privileged** expert: it reads the environment's true state (``env.unwrapped.sim``: the
scenario, the fleet configuration and velocities, the dynamics' limits and ``dt``), not the
observation. At :meth:`ExpertPolicy.reset` it plans from the fleet's actual configuration to the
goal with the planner pipeline (:func:`baselines.planning.pipeline.run_pipeline`: T-RRT, NEB,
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

Two options make the demonstrations consistent across episodes, which behaviour cloning needs
(an expert that plans each episode anew takes a different path and timing from nearly the same
start, so a clone averages them):

* ``reference="shared"``: plan once per scenario from the scenario's own start (planner seed
  ``reference_seed``), and track that one trajectory in every episode from wherever the fleet
  starts (the feedback pulls it on); replanning from the state happens only when the tracking
  error still exceeds ``replan_error``.
* ``clock="progress"``: the reference time is not a clock but the fleet's progress along the
  trajectory, the time of the nearest reference configuration (searched from the last one
  forward), so the action is a function of the state alone. A fleet that lags is not pulled
  along the path, only onto it, and ``act(obs, replan=False)`` gives the expert's action for
  any state a learner visits (DAgger's labels) without replanning.

Every random choice comes from the seed given to :meth:`ExpertPolicy.reset` (plan ``k`` of an
episode uses ``SeedSequence([seed, k])``; a shared reference ``SeedSequence([reference_seed])``),
and the planner runs on iteration budgets by default, so the same seed gives the same episode on
any machine.
"""

from __future__ import annotations

import hashlib
import math
import pickle
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from baselines.planning.pipeline import PipelineConfig, build_problem, run_pipeline
from baselines.planning.space import wrap_angle
from baselines.planning.trajectory import Trajectory, TrajectoryLimits

__all__ = ["ExpertConfig", "ExpertPolicy", "env_limits", "install_reference"]

# The shared references of this process (reference="shared"), by scenario and settings.
_SHARED: dict[str, Trajectory | None] = {}


def install_reference(key: str, trajectory: Trajectory | None) -> None:
    """Give this process the shared reference ``key`` (of :meth:`ExpertPolicy.shared_reference`)."""
    while len(_SHARED) >= 8:  # a few scenarios at a time (RandomForest draws a map per episode)
        _SHARED.pop(next(iter(_SHARED)))
    _SHARED[key] = trajectory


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
            formations at the price of costlier raw paths (``warehouse`` needed it before the
            planar workspace guide; see docs/results.md).
        limit_fraction: fraction of the env's speed, acceleration and yaw-rate limits the
            trajectory may use (the rest is the tracker's headroom).
        k_p: position gain, 1/s. k_yaw: yaw gain, 1/s.
        k_x, k_y: unicycle gains (1/s and 1/m^2).
        replan_error: largest robot position error before replanning, m.
        max_plans: plans per episode at most (the first included).
        hold_speed: speed cap of the final servo onto the goal, m/s.
        lookahead: differential drive: distance of the tracked point ahead of the axle, m.
        reference: ``"episode"`` (plan from the fleet's state at every reset) or ``"shared"``
            (one plan per scenario from its start, reused by every episode; see the module).
        reference_seed: planner seed of the shared reference.
        clock: ``"time"`` (the reference advances by ``dt`` per step) or ``"progress"`` (the
            reference time is the fleet's progress along the trajectory; see the module).
        progress_window: ``clock="progress"``: how far ahead of the last reference time the
            nearest configuration is searched, s.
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
    reference: str = "episode"
    reference_seed: int = 0
    clock: str = "time"
    progress_window: float = 2.0

    def __post_init__(self) -> None:
        if self.reference not in ("episode", "shared"):
            raise ValueError(f"reference = {self.reference!r} must be 'episode' or 'shared'")
        if self.clock not in ("time", "progress"):
            raise ValueError(f"clock = {self.clock!r} must be 'time' or 'progress'")
        if not 0 < self.limit_fraction <= 1:
            raise ValueError(f"limit_fraction = {self.limit_fraction!r} must be in (0, 1]")
        names = ("k_p", "k_yaw", "k_x", "k_y", "replan_error", "hold_speed", "lookahead")
        for name in (*names, "progress_window"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ExpertConfig.{name} = {v!r} must be finite and > 0")
        if self.fallback_iterations < 1:
            raise ValueError("ExpertConfig.fallback_iterations must be >= 1")
        if self.max_plans < 1:
            raise ValueError(f"ExpertConfig.max_plans = {self.max_plans!r} must be >= 1")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ExpertConfig:
        """The config of a :meth:`to_dict` (a dataset's metadata): its scalar settings, its
        pipeline's scalar settings and its fallback overrides (nested settings, such as the
        pipeline's NEB or guide parameters, keep their defaults)."""
        base = cls()
        top = {k: v for k, v in d.items() if k != "pipeline" and _is_scalar(v)}
        pipe = {k: v for k, v in dict(d.get("pipeline", {})).items() if _is_scalar(v)}
        known = {f.name for f in fields(base.pipeline)}
        out = base.with_overrides(top)
        pipeline = replace(out.pipeline, **{k: v for k, v in pipe.items() if k in known})
        fallback = dict(d.get("fallback_overrides", base.fallback_overrides))
        return replace(out, pipeline=pipeline, fallback_overrides=fallback)

    def with_overrides(self, overrides: Mapping[str, Any]) -> ExpertConfig:
        """A copy with top-level scalar fields replaced (``gcm demos --expert KEY=VALUE``).

        Raises ``ValueError`` naming the key for an unknown or non-scalar field or a value of
        the wrong type (ints are accepted for float fields).
        """
        scalars = {
            f.name: type(getattr(self, f.name))
            for f in fields(self)
            if isinstance(getattr(self, f.name), bool | int | float | str)
        }
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in scalars:
                raise ValueError(f"expert setting {key!r}: not one of {sorted(scalars)}")
            kind = scalars[key]
            ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
            if kind is float and isinstance(value, int) and not isinstance(value, bool):
                value, ok = float(value), True
            if not ok:
                raise ValueError(f"expert setting {key}={value!r}: expected a {kind.__name__}")
            changes[key] = value
        return replace(self, **changes)


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, bool | int | float | str)


def env_limits(dynamics: Any, fraction: float = 1.0) -> TrajectoryLimits:
    """The trajectory limits of an env's dynamics (``kinematic3d`` or ``planar``), scaled."""
    yaw_acc = getattr(dynamics, "yaw_acc_max", None)
    return TrajectoryLimits(
        v_max=fraction * float(dynamics.v_max),
        a_max=fraction * float(dynamics.a_max),
        yaw_rate_max=fraction * float(dynamics.yaw_rate_max),
        yaw_acc_max=None if yaw_acc is None else fraction * float(yaw_acc),
    )


class ExpertPolicy:
    """The planner pipeline as a policy: ``reset(env, seed)`` after ``env.reset``, then ``act``.

    Works on every GCM env (Gymnasium or PettingZoo, any registered id, any scenario file): it
    needs ``env.unwrapped.sim`` (a :class:`gcm_env.envs.fleet_sim.FleetSim`).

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
        if self.config.reference == "shared":
            self._use_shared()
        if self.trajectory is None:
            self._plan()

    def _use_shared(self) -> None:
        """Track the scenario's shared reference (planned once per process, from its start)."""
        key, traj = self.shared_reference(self._sim)
        self._set_trajectory(traj)

    def shared_reference(self, env: Any) -> tuple[str, Trajectory | None]:
        """``(key, trajectory)``: the shared reference of the scenario ``env`` is reset into.

        Planned once per process and settings (``None`` when that plan failed); ``key`` names
        the scenario's content and the settings, so :func:`install_reference` can hand the
        reference to another process (the workers of ``gcm demos``).
        """
        sim = getattr(getattr(env, "unwrapped", env), "sim", env)
        self._sim = sim
        limits = env_limits(sim.dynamics, self.config.limit_fraction)
        cfg = replace(self.config.pipeline, limits=limits)
        scenario = pickle.dumps(sim.scenario, protocol=4)
        text = repr((cfg, self.config.reference_seed)).encode()
        key = hashlib.sha256(scenario + text).hexdigest()
        if key not in _SHARED:
            t0 = time.perf_counter()
            seed = np.random.SeedSequence([self.config.reference_seed])
            start = sim.scenario.start.copy()
            result = run_pipeline(self._get_problem(), cfg, start=start, seed=seed)
            install_reference(key, result.trajectory if result.solved else None)
            self.plan_stats.append(
                {"solved": result.solved, "failure": result.failure, "shared": True}
            )
            self.planning_s += time.perf_counter() - t0
        return key, _SHARED[key]

    def _set_trajectory(self, traj: Trajectory | None) -> None:
        """Track ``traj`` from its start (and grid it for the progress clock)."""
        self.trajectory = traj
        self._t = 0.0
        if traj is not None and self.config.clock == "progress":
            step = 0.25 * self._dt
            self._grid_t = np.arange(0.0, traj.duration + step, step)
            self._grid_p = traj.at(self._grid_t)[..., :3]

    def _progress(self, q: np.ndarray) -> float:
        """The time of the reference configuration nearest ``q``, from the last one forward."""
        lo = np.searchsorted(self._grid_t, self._t - self._dt)
        hi = np.searchsorted(self._grid_t, self._t + self.config.progress_window) + 1
        d = np.sum((self._grid_p[lo:hi] - q[None, :, :3]) ** 2, axis=(1, 2))
        return float(self._grid_t[lo + int(np.argmin(d))])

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
        self._set_trajectory(traj)
        self.planning_s += time.perf_counter() - t0

    # ------------------------------------------------------------------ control

    def act(self, obs: Any = None, replan: bool = True) -> np.ndarray:
        """The action for the current step (flat, ``(N * action_dim,)``, float32 in [-1, 1]).

        ``replan=False`` never plans (the label of a state a learner visits, for DAgger): past
        ``replan_error`` the tracker still steers the fleet back onto the trajectory.
        """
        sim = self._sim
        if sim is None:
            raise RuntimeError("call ExpertPolicy.reset(env, seed) after env.reset()")
        q = sim.state.q
        progress = self.config.clock == "progress"
        can_plan = replan and self.plans < self.config.max_plans
        if self.trajectory is not None:
            if progress:
                self._t = self._progress(q)
            p_ref = self.trajectory.at(self._t)
            err = np.linalg.norm(p_ref[:, :3] - q[:, :3], axis=-1).max()
            if err > self.config.replan_error and can_plan:
                self._plan()
        elif can_plan:
            self._plan()
        if self.trajectory is None:  # no plan: hold still
            cmd = np.zeros((sim.n_robots, sim.action_dim))
            rate = 1.0
        elif self._diff_drive:
            cmd, rate = self._unicycle()
        else:
            cmd, rate = self._holonomic(), 1.0
        if not progress:
            self._t += rate * self._dt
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
