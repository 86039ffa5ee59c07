"""One fleet's episode (dynamics + world + task) built from :class:`EnvSettings`.

:class:`FleetSim` is the single-fleet simulation behind :class:`~gcm_env.envs.gym_env.GCMEnv`
and :class:`~gcm_env.envs.parallel_env.GCMParallelEnv`: it builds the dynamics, the world and
the task for a scenario, validates actions and tracks the progress term between steps. The
adapters only translate to their API. The vector env builds its batched dynamics, world and
task with the same :func:`make_dynamics` and :func:`make_world_task`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcm_env.dynamics.base import check_action, real_array
from gcm_env.envs.curriculum import StartCurriculum
from gcm_env.envs.settings import EnvSettings, resolve_scenario
from gcm_env.envs.starts import draw_start
from gcm_env.scenario import Scenario
from gcm_env.task import EpisodeTrack, Outcome, Task, TaskConfig
from gcm_env.world import World, WorldConfig, WorldState

__all__ = ["FleetSim", "first_sim", "make_dynamics", "make_world_task", "redraw_sim"]


def make_dynamics(scenario: Scenario, settings: EnvSettings, num_fleets: int | None = None):
    """The dynamics ``settings`` name on ``scenario``: one fleet, or ``num_fleets`` batched
    (:class:`~gcm_env.dynamics.kinematic3d.BatchedKinematic3D`,
    :class:`~gcm_env.dynamics.planar.BatchedPlanar`)."""
    s = settings
    common = dict(dt=s.dt, v_max=s.v_max, yaw_rate_max=s.yaw_rate_max, **s.dynamics_kwargs)
    if s.dynamics == "kinematic3d":
        from gcm_env.dynamics.kinematic3d import BatchedKinematic3D, Kinematic3D

        if num_fleets is None:
            return Kinematic3D(scenario.n_robots, **common)
        return BatchedKinematic3D(num_fleets, scenario.n_robots, **common)
    from gcm_env.dynamics.planar import BatchedPlanar, PlanarDynamics

    if num_fleets is None:
        return PlanarDynamics(scenario, drive=s.drive, **common)
    return BatchedPlanar(scenario, num_fleets, drive=s.drive, **common)


def make_world_task(scenario: Scenario, dynamics: Any, settings: EnvSettings) -> tuple[World, Task]:
    """The world (with the range sensor of ``settings.world_config``) and the task of
    ``dynamics`` on ``scenario``."""
    world = World.from_config(scenario, dynamics, settings.world_config)
    task = Task(
        scenario,
        settings.task_config,
        v_max=settings.v_max,
        n_rays=world.n_rays,
        ray_range=world.ray_range,
        action_dim=int(dynamics.action_dim),
    )
    world.measure_gradient = bool(settings.task_config.gradient_feature)
    return world, task


def first_sim(settings: EnvSettings) -> FleetSim:
    """An adapter's first :class:`FleetSim`: on ``settings.scenario``, or on a draw (seed 0) of
    its scenario generator.

    The draw only sizes the spaces; each reset draws a new scenario from the env's generator.
    """
    if settings.scenario_generator is not None:
        rng = np.random.default_rng(0)
        scenario = settings.scenario_generator(rng, **settings.generator_kwargs)
    else:
        scenario = settings.scenario
    return FleetSim(resolve_scenario(scenario), settings)


def redraw_sim(sim: FleetSim, settings: EnvSettings, rng: np.random.Generator) -> FleetSim:
    """A new :class:`FleetSim` on a scenario drawn from ``settings.scenario_generator`` with
    ``rng``, with ``sim``'s robot count.

    Raises:
        ValueError: the generator made a different number of robots than ``sim`` has.
    """
    scenario = settings.scenario_generator(rng, **settings.generator_kwargs)
    if scenario.n_robots != sim.n_robots:
        raise ValueError(
            f"the generator made {scenario.n_robots} robots, the env has "
            f"{sim.n_robots}; pass a fixed robot count in generator_kwargs"
        )
    return FleetSim(scenario, settings)


class FleetSim:
    """One fleet's episode: dynamics, world and task on a scenario.

    Args:
        scenario: the problem.
        settings: the env's settings (dynamics, sensor, task); default ``EnvSettings()``.

    Attributes:
        settings: the env's :class:`~gcm_env.envs.settings.EnvSettings`.
        state: the last :class:`~gcm_env.world.WorldState` (None before a reset).
        track: the task's memory of the episode (:class:`~gcm_env.task.EpisodeTrack`).
    """

    def __init__(self, scenario: Scenario, settings: EnvSettings | None = None) -> None:
        self.settings = settings if settings is not None else EnvSettings()
        self.scenario = scenario
        self.dynamics_name = self.settings.dynamics
        self.dynamics = make_dynamics(scenario, self.settings)
        self.world, self.task = make_world_task(scenario, self.dynamics, self.settings)
        self.n_robots = scenario.n_robots
        self.action_dim = int(self.dynamics.action_dim)
        self._action_shape = (self.n_robots, self.action_dim)
        self._flat_shape = (self.n_robots * self.action_dim,)
        self.state: WorldState | None = None
        self.track: EpisodeTrack | None = None

    @property
    def task_config(self) -> TaskConfig:
        """The task's weights and rules."""
        return self.settings.task_config

    @property
    def world_config(self) -> WorldConfig:
        """The world's range sensor."""
        return self.settings.world_config

    @property
    def planar(self) -> bool:
        return self.dynamics_name == "planar"

    @property
    def goal_distance(self) -> float:
        """Mean robot-to-goal distance of the current state, m (inf before a reset)."""
        return math.inf if self.track is None else float(self.track.goal_distance)

    def reset(
        self,
        rng: np.random.Generator,
        *,
        start_noise: float = 0.0,
        start: np.ndarray | None = None,
        curriculum: StartCurriculum | None = None,
    ) -> WorldState:
        """Start an episode (see :func:`~gcm_env.envs.starts.draw_start`): ``start`` if given
        (``ValueError`` naming the failed requirement when it is not a valid configuration),
        else a ``curriculum`` draw, else the scenario's start; plus admissible noise."""
        q0 = draw_start(
            self.world,
            rng,
            start_noise=start_noise,
            start=start,
            curriculum=curriculum,
            planar=self.planar,
            goal_tolerance=self.task.config.goal_tolerance,
        )
        self.state = self.world.reset(q0)
        self.track = self.task.begin(self.state)
        return self.state

    def check_action(self, action: Any) -> np.ndarray:
        """Validate one fleet's action: ``(N * action_dim,)`` or ``(N, action_dim)``, finite.

        Returns:
            (N, action_dim) float64, not clipped: the dynamics and the task clip to [-1, 1].

        Raises:
            ValueError: wrong shape, NaN or inf (the message says which).
        """
        a = real_array(action)
        if a.shape != self._action_shape:
            if a.shape != self._flat_shape:
                raise ValueError(
                    f"action has shape {a.shape}, expected {self._flat_shape} or "
                    f"{self._action_shape}"
                )
            a = a.reshape(self._action_shape)
        if not math.isfinite(a.sum()):
            check_action(a, self._action_shape)  # raises, naming the bad entry
        return a

    def step(self, action: Any) -> tuple[WorldState, Outcome]:
        """One control step under ``action`` (see :meth:`check_action`)."""
        a = self.check_action(action)
        self.state = self.world.step(a)
        out = self.task.outcome(self.state, a, self.track)
        return self.state, out
