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
from gcm_env.envs.curriculum import StartCurriculum
from gcm_env.scenario import Scenario, load_scenario
from gcm_env.task import EpisodeTrack, Outcome, Task, TaskConfig, sample_start
from gcm_env.world import RAY_PATTERNS, World, WorldState

__all__ = [
    "DYNAMICS",
    "FleetSim",
    "check_render_mode",
    "check_start",
    "check_start_noise",
    "draw_start",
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


def resolve_task_config(
    config: TaskConfig | Mapping[str, Any] | None,
    task_version: int = 0,
    horizon: int | None = None,
) -> TaskConfig:
    """A :class:`TaskConfig` from itself, or the version's defaults (v0: ``TaskConfig()``, v1:
    ``TaskConfig.v1(horizon)``) overlaid with a mapping of its fields (strict keys)."""
    if isinstance(config, TaskConfig):
        return config
    if task_version not in (0, 1):
        raise ValueError(f"task_version must be 0 or 1, got {task_version!r}")
    if task_version == 1:
        base = dict(horizon=1000 if horizon is None else int(horizon))
    else:
        base = {} if horizon is None else dict(horizon=int(horizon))
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        raise TypeError(f"task_config must be a TaskConfig, a dict or None, got {type(config)}")
    known = {f.name for f in fields(TaskConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise ValueError(f"task_config: unknown keys {unknown}; known: {sorted(known)}")
    values = {**base, **config}
    return TaskConfig.v1(**values) if task_version == 1 else TaskConfig(**values)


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
    task_version: int = 0,
    horizon: int | None = None,
) -> dict[str, Any]:
    """The keyword arguments of :class:`FleetSim` from an adapter's arguments (normalised)."""
    return dict(
        dynamics=dynamics,
        dt=float(dt),
        v_max=float(v_max),
        yaw_rate_max=float(yaw_rate_max),
        drive=drive,
        dynamics_kwargs=dict(dynamics_kwargs or {}),
        task_config=resolve_task_config(task_config, task_version, horizon),
    )


def pop_start_option(options: Mapping[str, Any] | None, warn: Callable[[str], Any]) -> Any:
    """The ``"start"`` reset option (None if absent); ``warn`` is told of any other key."""
    options = dict(options or {})
    start = options.pop("start", None)
    if options:
        warn(f"ignoring unknown reset options {sorted(options)}; known: ['start']")
    return start


def check_start(start: Any, world: World) -> np.ndarray:
    """The ``"start"`` reset option as an (N, 4) float64 array, or ``ValueError`` naming the
    requirement it breaks (shape, finiteness, bounds, obstacle, robot pair or lambda2)."""
    n = world.scenario.n_robots
    try:
        q0 = np.array(start, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"reset option 'start': not a numeric (N, 4) array ({e})") from None
    if q0.shape != (n, 4):
        raise ValueError(f"reset option 'start' has shape {q0.shape}, expected {(n, 4)}")
    why = world.explain_invalid(q0)
    if why is not None:
        raise ValueError(f"reset option 'start' is not a valid configuration: {why}")
    return q0


def draw_start(
    world: World,
    rng: np.random.Generator,
    *,
    start_noise: float = 0.0,
    start: Any = None,
    curriculum: StartCurriculum | None = None,
    planar: bool = False,
) -> np.ndarray:
    """One fleet's start (N, 4): the ``start`` option (checked), else a curriculum draw, else
    the scenario's start; then the admissible noise. Every adapter resets through this."""
    if start is not None:
        q0 = check_start(start, world)
    elif curriculum is not None:
        q0 = curriculum.draw(world.scenario, rng, world.is_admissible)
    else:
        q0 = world.scenario.start
    return sample_start(q0, start_noise, rng, world.is_admissible, planar=planar)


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
    """The world (with the range sensor ``task_config.rays`` names) and the task of
    ``dynamics`` on ``scenario``."""
    rays = RAY_PATTERNS[task_config.rays]()
    world = World(
        scenario,
        dynamics,
        ray_directions=rays,
        ray_range=task_config.ray_range,
        rays_see_bounds=task_config.rays_see_bounds,
    )
    task = Task(
        scenario, task_config, v_max=v_max, n_rays=len(rays), action_dim=int(dynamics.action_dim)
    )
    return world, task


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

    Attributes:
        state: the last :class:`~gcm_env.world.WorldState` (None before a reset).
        track: the task's memory of the episode (:class:`~gcm_env.task.EpisodeTrack`).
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
        self.track: EpisodeTrack | None = None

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
        """Start an episode (see :func:`draw_start`): ``start`` if given (``ValueError``
        naming the failed requirement when it is not a valid configuration), else a
        ``curriculum`` draw, else the scenario's start; plus admissible noise."""
        q0 = draw_start(
            self.world,
            rng,
            start_noise=start_noise,
            start=start,
            curriculum=curriculum,
            planar=self.planar,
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
        out = self.task.outcome(self.state, a, self.track)
        return self.state, out
