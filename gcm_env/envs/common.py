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
    "check_render_mode",
    "check_start_noise",
    "first_sim",
    "fleet_sim_kwargs",
    "make_renderer",
    "make_world_task",
    "pop_start_option",
    "redraw_sim",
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


def check_render_mode(render_mode: str | None, render_modes: list[str]) -> None:
    """Raise ``ValueError`` unless ``render_mode`` is None or one of ``render_modes``."""
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode must be one of {render_modes} or None, got {render_mode!r}")


def check_start_noise(start_noise: float) -> float:
    """``start_noise`` (standard deviation, m and rad) as a float; ``ValueError`` if < 0 or NaN."""
    if not (np.isfinite(start_noise) and start_noise >= 0):
        raise ValueError(f"start_noise must be finite and >= 0, got {start_noise!r}")
    return float(start_noise)


def fleet_sim_kwargs(
    *,
    dynamics: str,
    dt: float,
    v_max: float,
    yaw_rate_max: float,
    drive: str,
    dynamics_kwargs: Mapping[str, Any] | None,
    task_config: TaskConfig | Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The keyword arguments of :class:`FleetSim` from an adapter's arguments (normalised)."""
    return dict(
        dynamics=dynamics,
        dt=float(dt),
        v_max=float(v_max),
        yaw_rate_max=float(yaw_rate_max),
        drive=drive,
        dynamics_kwargs=dict(dynamics_kwargs or {}),
        task_config=resolve_task_config(task_config),
    )


def pop_start_option(options: Mapping[str, Any] | None, warn: Callable[[str], Any]) -> Any:
    """The ``"start"`` reset option (None if absent); ``warn`` is told of any other key."""
    options = dict(options or {})
    start = options.pop("start", None)
    if options:
        warn(f"ignoring unknown reset options {sorted(options)}; known: ['start']")
    return start


def first_sim(
    scenario: ScenarioLike,
    generator: ScenarioGenerator | None,
    generator_kwargs: Mapping[str, Any],
    sim_kwargs: Mapping[str, Any],
) -> FleetSim:
    """An adapter's first :class:`FleetSim`: on ``scenario``, or on a generator's draw (seed 0).

    The draw only sizes the spaces; each reset draws a new scenario from the env's generator.
    """
    if generator is not None:
        scenario = generator(np.random.default_rng(0), **generator_kwargs)
    return FleetSim(resolve_scenario(scenario), **sim_kwargs)


def redraw_sim(
    sim: FleetSim,
    generator: ScenarioGenerator,
    rng: np.random.Generator,
    generator_kwargs: Mapping[str, Any],
    sim_kwargs: Mapping[str, Any],
) -> FleetSim:
    """A new :class:`FleetSim` on a scenario drawn from ``generator``, with ``sim``'s robot count.

    Raises:
        ValueError: the generator made a different number of robots than ``sim`` has.
    """
    scenario = generator(rng, **generator_kwargs)
    if scenario.n_robots != sim.n_robots:
        raise ValueError(
            f"the generator made {scenario.n_robots} robots, the env has "
            f"{sim.n_robots}; pass a fixed robot count in generator_kwargs"
        )
    return FleetSim(scenario, **sim_kwargs)


def make_renderer(
    scenario: Scenario, render_size: tuple[int, int], render_mode: str, render_fps: float
):
    """A :class:`~gcm_env.render.Renderer` of ``render_size`` (width, height) pixels.

    ``render_fps`` paces the ``"human"`` window; other modes are not paced.
    """
    try:
        from gcm_env.render import Renderer
    except ImportError as e:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("rendering needs matplotlib: pip install matplotlib") from e
    fps = render_fps if render_mode == "human" else 0.0
    return Renderer(scenario, width=render_size[0], height=render_size[1], fps=fps)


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


def make_world_task(
    scenario: Scenario, dynamics: Any, task_config: TaskConfig, v_max: float
) -> tuple[World, Task]:
    """The world (with the default range sensor) and the task of ``dynamics`` on ``scenario``."""
    rays = default_ray_directions()
    world = World(
        scenario,
        dynamics,
        ray_directions=rays,
        ray_range=task_config.ray_range,
        rays_see_bounds=task_config.rays_see_bounds,
    )
    return world, Task(scenario, task_config, v_max=v_max, n_rays=len(rays))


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
        self.world, self.task = make_world_task(scenario, self.dynamics, self.task_config, v_max)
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
