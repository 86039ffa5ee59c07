"""Gymnasium adapter: one fleet, centralised observation, one flat action."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gcm_env.envs.fleet_sim import FleetSim, first_sim, redraw_sim
from gcm_env.envs.rendering import make_renderer
from gcm_env.envs.settings import EnvSettings, ScenarioLike, check_render_mode
from gcm_env.envs.starts import pop_start_option
from gcm_env.task import TaskConfig

__all__ = ["GCMEnv"]


class GCMEnv(gym.Env):
    """A robot fleet reaching a goal formation while keeping generalized connectivity.

    ## Description

    N robots (quadrotors, or ground robots with ``dynamics="planar"``) start in a formation and
    must reach a goal formation through a scenario's obstacles, while the fleet's graph stays
    connected under the generalized-connectivity model (GCM) of Solana et al. (MRS 2017): every
    pair of robots is linked with a weight that falls with distance, loss of line of sight and
    departure from a preferred distance, and drops to zero for a robot that comes too close to
    an obstacle or to another robot. The algebraic connectivity ``lambda2`` of that weighted
    graph gives the cost ``c(lambda2) = c_max * exp(xi * (lambda2_min - lambda2))`` (``c_max``
    below ``lambda2_min``).

    ## Action space

    ``Box(-1, 1, (N * action_dim,), float32)``, robot-major (robot 0's command first; an array
    of shape ``(N, action_dim)`` is accepted too). Values outside [-1, 1] are clipped; NaN, inf
    or a wrong shape raise ``ValueError``.

    | dynamics | action_dim | command of one robot, each scaled from [-1, 1] |
    |---|---|---|
    | ``kinematic3d`` | 4 | ``vx, vy, vz`` (world frame), ``yaw_rate`` |
    | ``planar``, ``drive="holonomic"`` | 3 | ``vx, vy`` (world frame), ``yaw_rate`` |
    | ``planar``, ``drive="diff_drive"`` | 2 | forward speed ``v``, ``yaw_rate`` |

    Velocities scale by ``v_max`` (the norm is capped at ``v_max``), yaw rates by
    ``yaw_rate_max``; the dynamics limit the acceleration (``a_max``, 1 m/s^2 for
    ``kinematic3d``).

    ## Observation space

    ``Box(-1, 1, (obs_dim,), float32)``, ``obs_dim = (12 + R) N + 2 N (N - 1) + 1``
    (129 for 4 robots and R = 14 rays); never NaN or infinite. ``extent`` is the size of the
    bounds box per axis; pairs ``i < j`` in row-major order.

    | slice | length | content |
    |---|---|---|
    | goal_offset | 3N | ``(goal_i - p_i) / extent`` |
    | position | 3N | ``2 (p_i - bounds.min) / extent - 1`` |
    | velocity | 3N | ``v_i / v_max`` |
    | yaw_sin_cos | 2N | ``sin(yaw_i), cos(yaw_i)`` |
    | pair_offset | 3N(N-1)/2 | ``(p_j - p_i) / extent``, ``i < j`` |
    | rays | RN | range readings ``/ ray_range`` (1: nothing within range), robot-major |
    | alpha | N | per-robot hard-requirement weight ``alpha_i`` (0: violation) |
    | lambda2 | 1 | ``lambda2 / N`` |
    | adjacency | N(N-1)/2 | GCM link weights ``A_ij``, ``i < j`` |

    The range sensor reads the distance to the first obstacle or bounds wall along R = 14
    fixed world-frame directions (the 6 axes, then the 8 cube diagonals), capped at
    ``ray_range`` (2 m); ``world_config={"rays": "ring"}`` takes a lidar-like ring of 34
    (:class:`~gcm_env.world.WorldConfig`).

    ## Rewards

    v0, per step, with the weights of :class:`~gcm_env.task.TaskConfig` (``task_config``)::

        - w_cost * c(lambda2) / c_max            (w_cost = 1)
        + w_progress * (d_prev - d)              (w_progress = 10; d = mean robot-goal distance, m)
        - w_action * mean_i |a_i|^2              (w_action = 0.01)
        + success_bonus on success               (10)
        - violation_penalty on a violation       (10)

    v1 (``TaskConfig.v1(horizon)``, the ``-v1`` ids; ``H`` = the time limit, ``d_0`` the initial
    mean goal distance, ``A`` = action_dim)::

        - (5 / H) * c(lambda2) / c_max
        + 10 * (d_prev - d) / max(d_0, goal_tolerance)       (sums to at most 10 per episode)
        - (0.1 / H) * mean_i |a_i|^2 / A
        + phi(s) - phi(s_prev)     bounds-margin shaping, phi = -mean_i max(0, 1 - b_i / 0.3)^2
        + 50 on success, - 25 on a violation

    Bound (proved in :mod:`gcm_env.task`): every successful episode returns more than every
    unsuccessful one (50 > 2 * 10 + 5 + 0.1 + 2 * 1), and a violation returns less than zero
    and less than hovering for the whole time limit (25 > 10 + 1 + 5 + 0.1), so no progress
    pays for the crash it ends in. ``info["cost"]`` is the Safety-Gymnasium constraint cost in
    v1 (1.0 on a step with ``lambda2 < lambda2_min``), ``info["gcm_cost"]`` the GCM cost; pass
    ``task_config={"terminate_on_low_lambda2": True}`` to end the episode on it.

    ## Starting state

    The scenario's start formation, at rest; with ``start_noise > 0`` Gaussian noise of that
    standard deviation (m on x, y, z; rad on yaw; no z noise for planar robots) from
    ``self.np_random``, redrawn until no hard requirement is violated.
    ``reset(options={"start": q0})`` starts from ``q0`` ``(N, 4)`` instead; an invalid ``q0``
    raises ``ValueError`` naming the requirement that fails (bounds, obstacle, robot pair or
    ``lambda2``). With ``curriculum=`` (a :class:`~gcm_env.envs.curriculum.StartCurriculum` or a
    dict of its arguments) starts are drawn along a reference path, nearer the goal first;
    ``env.unwrapped.set_curriculum_difficulty(d)`` raises the knob.

    ## Episode end

    * Termination, violation (with the penalty): a robot within ``d_m`` of an obstacle
      (``"obstacle"``); two robots closer than ``dxy_min`` horizontally and ``dz_min``
      vertically (``"robot_collision"``); a robot out of the bounds (``"out_of_bounds"``);
      with ``terminate_on_low_lambda2=True`` also ``lambda2 < lambda2_min``
      (``"low_connectivity"``).
    * Termination, success (with the bonus): every robot within ``goal_tolerance`` (0.3 m) of
      its goal position (``"success"``); in v1 also ``lambda2 >= lambda2_min`` at every step,
      else ``"goal_without_connectivity"`` (neither bonus nor penalty).
    * Truncation: the registry's ``max_episode_steps`` (see
      :mod:`gcm_env.envs.registration`).
    * ``step()`` after a termination (or before the first ``reset()``) raises ``RuntimeError``,
      as the PettingZoo env does.

    ``info`` holds ``lambda2``, ``cost``, ``adjacency`` (N, N), ``alpha`` (N,),
    ``min_clearance`` (m), ``goal_distance`` (m), ``is_success`` and ``termination_cause``
    (``""`` while the episode runs).

    ## Arguments

    The keywords below, each a field of :class:`~gcm_env.envs.settings.EnvSettings` (checked
    there, and kept as ``env.settings``); or ``settings=`` an ``EnvSettings`` alone.

    ```python
    gymnasium.make("gcm_env/Academic-v0")       # also Forest-v0, RandomForest-v0, Open-v0,
                                                # PlanarAcademic-v0, PlanarAcademicDiffDrive-v0,
                                                # PlanarWarehouse-v0
    gymnasium.make("gcm_env/GCM-v0", scenario="path/to/my.yaml", dynamics="kinematic3d")
    ```

    * ``scenario``: a shipped scenario name, a YAML path or a :class:`~gcm_env.scenario.Scenario`.
    * ``dynamics``: ``"kinematic3d"`` (default) or ``"planar"`` (pymunk ground robots).
    * ``drive``: ``"holonomic"`` (default) or ``"diff_drive"`` (planar only).
    * ``dt``: control step, s (0.1). ``v_max``: speed scale, m/s (1). ``yaw_rate_max``: rad/s (1).
    * ``dynamics_kwargs``: further arguments of the dynamics (e.g. ``a_max``, ``yaw_acc_max``,
      ``robot_radius``).
    * ``task_config``: a :class:`~gcm_env.task.TaskConfig`, or a dict of its fields laid over
      the version's defaults.
    * ``world_config``: the range sensor, a :class:`~gcm_env.world.WorldConfig` or a dict of
      its fields (``rays``, ``ray_range``, ``rays_see_bounds``; inside ``task_config``, where
      they used to be, they are still accepted and moved here).
    * ``task_version``: 0 (``TaskConfig()``) or 1 (``TaskConfig.v1``); ``horizon``: the v1
      horizon (the ``-v1`` ids pass their time limit; default: ``gcm_env/GCM-v1``'s, 2000).
    * ``curriculum``: a start curriculum (see Starting state).
    * ``start_noise``: standard deviation of the start noise (0).
    * ``scenario_generator``: ``"forest"`` or a callable ``f(rng, **generator_kwargs)``
      returning a new scenario at every reset (from ``self.np_random``); the robot count must
      not change. ``generator_kwargs``: its arguments.
    * ``render_mode``: ``"rgb_array"`` or ``"human"``; ``render_size``: (width, height) pixels.

    ## Version history

    * v1: the learnable task (``TaskConfig.v1``): bounded reward (progress as a fraction of the
      initial distance, living terms spread over the horizon, success bonus 50, violation
      penalty 25, bounds-margin shaping), success needs ``lambda2 >= lambda2_min`` at every step,
      ``info["cost"]`` is the constraint cost; time limits for the planner expert.
    * v0: initial release. Since v1's release, on every version: the hard requirements are the
      model's (the alpha cylinder includes its boundary), an invalid ``start`` option raises,
      and ``step()`` after termination raises; the v0 time limits were raised to fit the
      planner expert (1.5 times its 95th-percentile episode length).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: ScenarioLike | None = None,
        *,
        settings: EnvSettings | None = None,
        **kwargs: Any,
    ) -> None:
        if scenario is not None:
            kwargs["scenario"] = scenario
        self.settings = s = EnvSettings.of(settings, kwargs, "GCMEnv")
        if s.max_episode_steps is not None:
            raise ValueError(
                "GCMEnv leaves the episode length to gymnasium.make(..., max_episode_steps=N); "
                f"its settings have max_episode_steps={s.max_episode_steps}"
            )
        check_render_mode(s.render_mode, self.metadata["render_modes"])
        self.start_noise = s.start_noise
        self.curriculum = s.make_curriculum()
        self.render_mode = s.render_mode
        self.render_size = s.render_size
        self._sim = first_sim(s)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / s.dt)}
        task = self._sim.task
        n_act = self._sim.n_robots * self._sim.action_dim
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (task.obs_dim,), dtype=np.float32)
        self._renderer = None
        self._steps = 0
        self._done = True  # no episode yet: step() needs a reset() first

    # ------------------------------------------------------------------ properties

    @property
    def scenario(self):
        """The current scenario (a new one after each reset with a generator)."""
        return self._sim.scenario

    @property
    def sim(self) -> FleetSim:
        """The fleet simulation (dynamics, world, task) behind the env."""
        return self._sim

    @property
    def task_config(self) -> TaskConfig:
        """The task's weights and rules."""
        return self._sim.task_config

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        """Raise (or lower) the start curriculum's knob, in [0, 1]; from the next reset."""
        if self.curriculum is None:
            raise ValueError("this env has no start curriculum; make it with curriculum={...}")
        self.curriculum.set_difficulty(difficulty)

    # ------------------------------------------------------------------ API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        start = pop_start_option(options, gym.logger.warn)
        if self.settings.scenario_generator is not None:
            self._sim = redraw_sim(self._sim, self.settings, self.np_random)
            if self._renderer is not None:
                self._renderer.set_scenario(self._sim.scenario)
        state = self._sim.reset(
            self.np_random, start_noise=self.start_noise, start=start, curriculum=self.curriculum
        )
        self._steps = 0
        self._done = False
        if self.render_mode == "human":
            self.render()
        return self._sim.task.observe(state, self._sim.track.connected), self._sim.task.info(state)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError(
                "step() called on a finished episode (or before the first reset); call reset()"
            )
        state, out = self._sim.step(action)
        self._done = bool(out.terminated)
        self._steps += 1
        horizon = self._sim.task_config.horizon
        if horizon is not None and self._steps == horizon + 1:
            gym.logger.warn(
                f"episode longer than the task's horizon ({horizon} steps): the v1 reward bound "
                "assumes episodes of at most horizon steps; pass horizon= with max_episode_steps="
            )
        obs = self._sim.task.observe(state, self._sim.track.connected)
        info = self._sim.task.info(state, out)
        if self.render_mode == "human":
            self.render()
        return obs, float(out.reward), bool(out.terminated), False, info

    def render(self) -> np.ndarray | None:
        """Draw the fleet (``rgb_array``: an (H, W, 3) uint8 frame; ``human``: a window)."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or "
                "'human' to gymnasium.make"
            )
            return None
        state = self._sim.state
        if state is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            self._renderer = make_renderer(
                self.scenario, self.render_size, self.render_mode, self.metadata["render_fps"]
            )
        title = f"{self.scenario.name}  step {self._steps}"
        return self._renderer.render(state.q, state.adjacency, mode=self.render_mode, title=title)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
