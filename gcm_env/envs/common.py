"""What the adapters share: argument parsing and one fleet episode (dynamics + world + task).

:class:`FleetSim` is the single-fleet simulation behind :class:`~gcm_env.envs.gym_env.GCMEnv`
and :class:`~gcm_env.envs.parallel_env.GCMParallelEnv`: it builds the dynamics, the world and
the task for a scenario, validates actions and tracks the progress term between steps. The
adapters only translate to their API.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import fields
from os import PathLike
from typing import Any

import numpy as np

from gcm_env.dynamics.base import check_action
from gcm_env.scenario import Scenario, load_scenario
from gcm_env.task import Outcome, Task, TaskConfig, sample_start
from gcm_env.world import World, WorldState, default_ray_directions

__all__ = [
    "DYNAMICS",
    "FleetSim",
    "resolve_generator",
    "resolve_scenario",
    "resolve_task_config",
]

#: Names accepted by the ``dynamics`` argument.
DYNAMICS = ("kinematic3d", "planar")

ScenarioLike = str | PathLike | Scenario
ScenarioGenerator = Callable[..., Scenario]


def resolve_scenario(scenario: ScenarioLike) -> Scenario:
    """A :class:`Scenario` from itself, a shipped name or a YAML path."""
    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)


def resolve_task_config(config: TaskConfig | Mapping[str, Any] | None) -> TaskConfig:
    """A :class:`TaskConfig` from itself, a mapping of its fields (strict keys) or None."""
    if config is None:
        return TaskConfig()
    if isinstance(config, TaskConfig):
        return config
    if isinstance(config, Mapping):
        known = {f.name for f in fields(TaskConfig)}
        unknown = sorted(set(config) - known)
        if unknown:
            raise ValueError(f"task_config: unknown keys {unknown}; known: {sorted(known)}")
        return TaskConfig(**config)
    raise TypeError(f"task_config must be a TaskConfig, a dict or None, got {type(config)}")


def resolve_generator(generator: str | ScenarioGenerator | None) -> ScenarioGenerator | None:
    """A scenario generator ``f(rng, **kwargs) -> Scenario`` from a name or a callable.

    Names: ``"forest"`` (:func:`gcm_env.generate.generate_forest`).
    """
    if generator is None or callable(generator):
        return generator
    if generator == "forest":
        from gcm_env.generate import generate_forest

        return generate_forest
    raise ValueError(f"unknown scenario generator {generator!r}; known: 'forest' or a callable")


def make_dynamics(
    scenario: Scenario,
    dynamics: str,
    *,
    dt: float,
    v_max: float,
    yaw_rate_max: float,
    drive: str,
    dynamics_kwargs: Mapping[str, Any] | None,
):
    """Build one fleet's dynamics by name (``"kinematic3d"`` or ``"planar"``)."""
    kw = dict(dynamics_kwargs or {})
    if dynamics == "kinematic3d":
        from gcm_env.dynamics.kinematic3d import Kinematic3D

        if drive != "holonomic":
            raise ValueError(f"drive={drive!r} applies to dynamics='planar' only")
        return Kinematic3D(scenario.n_robots, dt=dt, v_max=v_max, yaw_rate_max=yaw_rate_max, **kw)
    if dynamics == "planar":
        from gcm_env.dynamics.planar import PlanarDynamics

        return PlanarDynamics(
            scenario, dt=dt, drive=drive, v_max=v_max, yaw_rate_max=yaw_rate_max, **kw
        )
    raise ValueError(f"unknown dynamics {dynamics!r}; known: {DYNAMICS}")


class FleetSim:
    """One fleet's episode: dynamics, world and task on a scenario.

    Args:
        scenario: the problem.
        dynamics: ``"kinematic3d"`` or ``"planar"``.
        dt: control step, s.
        v_max: speed scale of the commands, m/s.
        yaw_rate_max: yaw-rate scale of the commands, rad/s.
        drive: ``"holonomic"`` or ``"diff_drive"`` (planar only).
        dynamics_kwargs: further arguments of the dynamics class.
        task_config: the task's weights and rules.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        dynamics: str = "kinematic3d",
        dt: float = 0.1,
        v_max: float = 1.0,
        yaw_rate_max: float = 1.0,
        drive: str = "holonomic",
        dynamics_kwargs: Mapping[str, Any] | None = None,
        task_config: TaskConfig | None = None,
    ) -> None:
        self.scenario = scenario
        self.dynamics_name = dynamics
        self.task_config = task_config if task_config is not None else TaskConfig()
        self.dynamics = make_dynamics(
            scenario,
            dynamics,
            dt=dt,
            v_max=v_max,
            yaw_rate_max=yaw_rate_max,
            drive=drive,
            dynamics_kwargs=dynamics_kwargs,
        )
        rays = default_ray_directions()
        self.world = World(
            scenario,
            self.dynamics,
            ray_directions=rays,
            ray_range=self.task_config.ray_range,
            rays_see_bounds=self.task_config.rays_see_bounds,
        )
        self.task = Task(scenario, self.task_config, v_max=v_max, n_rays=len(rays))
        self.n_robots = scenario.n_robots
        self.action_dim = int(self.dynamics.action_dim)
        self._action_shape = (self.n_robots, self.action_dim)
        self._flat_shape = (self.n_robots * self.action_dim,)
        self.state: WorldState | None = None
        self.goal_distance = math.inf

    @property
    def planar(self) -> bool:
        return self.dynamics_name == "planar"

    def reset(
        self,
        rng: np.random.Generator,
        *,
        start_noise: float = 0.0,
        start: np.ndarray | None = None,
    ) -> WorldState:
        """Start an episode at ``start`` (default: the scenario's), plus admissible noise."""
        q0 = self.scenario.start if start is None else np.asarray(start, dtype=np.float64)
        if q0.shape != (self.n_robots, 4):
            raise ValueError(f"start has shape {q0.shape}, expected {(self.n_robots, 4)}")
        q0 = sample_start(q0, start_noise, rng, self.world.is_admissible, planar=self.planar)
        self.state = self.world.reset(q0)
        self.goal_distance = self.task.goal_distance(self.state)
        return self.state

    def check_action(self, action: Any) -> np.ndarray:
        """Validate one fleet's action: ``(N * action_dim,)`` or ``(N, action_dim)``, finite.

        Returns:
            (N, action_dim) float64, not clipped: the dynamics and the task clip to [-1, 1].

        Raises:
            ValueError: wrong shape, NaN or inf (the message says which).
        """
        a = np.asarray(action, dtype=np.float64)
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
        out = self.task.outcome(self.state, a, self.goal_distance)
        self.goal_distance = out.goal_distance
        return self.state, out
