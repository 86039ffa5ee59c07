"""What an env is built from: one frozen :class:`EnvSettings`, validated in one place.

The Gymnasium env, the PettingZoo parallel env and the native vector env take the same keyword
arguments (``gymnasium.make`` kwargs, the ``env_kwargs`` saved beside trained models and in
Minari dataset metadata); each builds an :class:`EnvSettings` from them and keeps it as
``env.settings``, or takes one ready-made (``settings=``). Every check of those arguments and
every error message about them is here.

Two arguments moved since they were first saved, and the old spellings still work:

* the range-sensor settings (``rays``, ``ray_range``, ``rays_see_bounds``) belong to the world
  (``world_config``, a :class:`~gcm_env.world.WorldConfig`); given inside ``task_config`` they
  are moved there, with a ``DeprecationWarning``, so ``task_config={"rays": "ring"}`` (every
  ring-sensor model in ``models/``) builds the same env as ``world_config={"rays": "ring"}``;
* the episode length has one source, the table of ids (:mod:`gcm_env.envs.registration`): the
  v1 ``horizon`` defaults to the env's episode length (``max_cycles`` of the PettingZoo env,
  ``max_episode_steps`` of the vector env), else to that of ``gcm_env/GCM-v1``, the id a bare
  constructor is.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import InitVar, dataclass, field, fields
from os import PathLike
from typing import Any

from gcm_env.envs.curriculum import StartCurriculum, resolve_curriculum
from gcm_env.envs.registration import episode_steps
from gcm_env.scenario import Scenario, load_scenario
from gcm_env.task import TaskConfig
from gcm_env.world import SENSOR_KEYS, WorldConfig

__all__ = [
    "DRIVES",
    "DYNAMICS",
    "RENDER_MODES",
    "EnvSettings",
    "ScenarioGenerator",
    "ScenarioLike",
    "check_render_mode",
    "check_start_noise",
    "resolve_generator",
    "resolve_scenario",
    "resolve_task_config",
    "resolve_world_config",
]

#: Names accepted by the ``dynamics`` argument.
DYNAMICS = ("kinematic3d", "planar")
#: Names accepted by the ``drive`` argument (``diff_drive``: planar only).
DRIVES = ("holonomic", "diff_drive")
#: Every render mode some adapter offers (each adapter lists its own in ``metadata``).
RENDER_MODES = ("human", "rgb_array")

ScenarioLike = str | PathLike | Scenario
ScenarioGenerator = Callable[..., Scenario]


def resolve_scenario(scenario: ScenarioLike) -> Scenario:
    """A :class:`Scenario` from itself, a shipped name or a YAML path."""
    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)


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


def check_render_mode(render_mode: str | None, render_modes: list[str] | tuple[str, ...]) -> None:
    """Raise ``ValueError`` unless ``render_mode`` is None or one of ``render_modes``."""
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(
            f"render_mode must be one of {list(render_modes)} or None, got {render_mode!r}"
        )


def check_start_noise(start_noise: float) -> float:
    """``start_noise`` (standard deviation, m and rad) as a float; ``ValueError`` if < 0 or NaN."""
    if not (_is_number(start_noise) and math.isfinite(start_noise) and start_noise >= 0):
        raise ValueError(f"start_noise must be finite and >= 0, got {start_noise!r}")
    return float(start_noise)


def resolve_task_config(
    config: TaskConfig | Mapping[str, Any] | None,
    task_version: int = 0,
    horizon: int | None = None,
) -> TaskConfig:
    """A :class:`TaskConfig` from itself, or the version's defaults (v0: ``TaskConfig()``, v1:
    ``TaskConfig.v1(horizon)``, ``horizon`` None meaning ``gcm_env/GCM-v1``'s episode length)
    overlaid with a mapping of its fields (strict keys; sensor keys: see
    :func:`resolve_world_config`)."""
    if isinstance(config, TaskConfig):
        return config
    if task_version not in (0, 1) or isinstance(task_version, bool):
        raise ValueError(f"task_version must be 0 or 1, got {task_version!r}")
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        raise TypeError(f"task_config must be a TaskConfig, a dict or None, got {type(config)}")
    known = {f.name for f in fields(TaskConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise ValueError(f"task_config: unknown keys {unknown}; known: {sorted(known)}")
    if task_version == 1:
        steps = episode_steps(1) if horizon is None else int(horizon)
        return TaskConfig.v1(**{"horizon": steps, **config})
    base = {} if horizon is None else {"horizon": int(horizon)}
    return TaskConfig(**{**base, **config})


def resolve_world_config(
    config: WorldConfig | Mapping[str, Any] | None,
    moved: Mapping[str, Any] | None = None,
) -> WorldConfig:
    """A :class:`WorldConfig` from itself or a mapping of its fields (strict keys), plus the
    sensor keys ``moved`` out of a ``task_config`` mapping (given twice: ``ValueError``)."""
    moved = dict(moved or {})
    if isinstance(config, WorldConfig):
        if moved:
            raise ValueError(
                f"task_config carries the sensor settings {sorted(moved)} and world_config is "
                "given too; pass them in world_config only"
            )
        return config
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        raise TypeError(f"world_config must be a WorldConfig, a dict or None, got {type(config)}")
    unknown = sorted(set(config) - set(SENSOR_KEYS))
    if unknown:
        raise ValueError(f"world_config: unknown keys {unknown}; known: {sorted(SENSOR_KEYS)}")
    twice = sorted(set(config) & set(moved))
    if twice:
        raise ValueError(f"{twice} given in both task_config and world_config; keep world_config's")
    return WorldConfig(**{**moved, **config})


def _split_sensor_keys(
    config: TaskConfig | Mapping[str, Any] | None,
) -> tuple[TaskConfig | Mapping[str, Any] | None, dict[str, Any]]:
    """``task_config`` without the sensor keys it used to carry, and those keys."""
    if not isinstance(config, Mapping):
        return config, {}
    moved = {k: config[k] for k in SENSOR_KEYS if k in config}
    if not moved:
        return config, {}
    warnings.warn(
        f"task_config keys {sorted(moved)} are the world's range sensor now: pass "
        f"world_config={moved!r}",
        DeprecationWarning,
        stacklevel=5,
    )
    return {k: v for k, v in config.items() if k not in SENSOR_KEYS}, moved


def _is_number(x: Any) -> bool:
    try:
        float(x)
    except (TypeError, ValueError):
        return False
    return not isinstance(x, bool | str)


#: Largest magnitude of a number among the dynamics' settings (``v_max``, ``a_max``, ...): as
#: the scenario's lengths (``gcm_env.scenario.MAX_LENGTH``); beyond, observations overflow.
MAX_SETTING = 1e6


def _positive(name: str, value: Any) -> float:
    if not (_is_number(value) and math.isfinite(value) and 0 < value <= MAX_SETTING):
        raise ValueError(f"{name} must be a finite number in (0, {MAX_SETTING:g}], got {value!r}")
    return float(value)


def _check_dynamics_kwargs(kwargs: Mapping[str, Any]) -> None:
    """Every number among ``dynamics_kwargs`` finite and within +-:data:`MAX_SETTING`."""
    for key, value in kwargs.items():
        if isinstance(value, bool) or not _is_number(value):
            continue  # names and flags: the dynamics class checks them
        if not (math.isfinite(float(value)) and abs(float(value)) <= MAX_SETTING):
            raise ValueError(
                f"dynamics_kwargs[{key!r}] must be finite and within +-{MAX_SETTING:g}, "
                f"got {value!r}"
            )


def _mapping(name: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a dict or None, got {type(value)}")
    return dict(value)


@dataclass(frozen=True)
class EnvSettings:
    """Everything a GCM env is built from; the keyword arguments of every adapter.

    Built from those keyword arguments (``EnvSettings(**kwargs)``; the ``-v1`` ids pass
    ``task_version=1`` and ``horizon``), checked once here, then read-only: an adapter keeps it
    as ``env.settings``, and ``GCMEnv(settings=s)``, ``GCMParallelEnv(settings=s)`` or
    ``GCMVectorEnv(num_envs, settings=s)`` build from it. The mapping fields hold copies.

    Attributes:
        scenario: a shipped scenario name, a YAML path or a :class:`~gcm_env.scenario.Scenario`.
        dynamics: ``"kinematic3d"`` (quadrotors) or ``"planar"`` (pymunk ground robots).
        drive: ``"holonomic"`` or ``"diff_drive"`` (planar only).
        dt: control step, s.
        v_max: speed scale of the commands, m/s.
        yaw_rate_max: yaw-rate scale of the commands, rad/s.
        dynamics_kwargs: further arguments of the dynamics class (e.g. ``a_max``,
            ``yaw_acc_max``, ``robot_radius``).
        task_config: the task's weights and rules (a :class:`~gcm_env.task.TaskConfig`; given
            as a dict, its fields laid over the version's defaults).
        world_config: the world's range sensor (a :class:`~gcm_env.world.WorldConfig`; a dict
            of its fields).
        task_version: 0 (``TaskConfig()``) or 1 (``TaskConfig.v1``).
        curriculum: a :class:`~gcm_env.envs.curriculum.StartCurriculum` (shared by the envs
            built from these settings), a dict of its arguments (each env makes its own) or
            None.
        start_noise: standard deviation of the start noise, m and rad.
        scenario_generator: None, ``"forest"`` or a callable ``f(rng, **generator_kwargs)``
            returning a new scenario at every reset (resolved to the callable).
        generator_kwargs: the generator's arguments.
        max_episode_steps: the env's own episode length (the PettingZoo env's ``max_cycles``,
            the vector env's ``max_episode_steps``); None: none of its own (the Gymnasium env
            leaves it to ``gymnasium.make``'s time limit).
        render_mode: None, ``"rgb_array"`` or ``"human"`` (as the adapter offers).
        render_size: (width, height) of a frame, pixels.
        horizon: (init only) the v1 horizon; None: ``max_episode_steps``, else the episode
            length of ``gcm_env/GCM-v1``. Ends up in ``task_config.horizon``.
    """

    scenario: ScenarioLike = "academic"
    dynamics: str = "kinematic3d"
    drive: str = "holonomic"
    dt: float = 0.1
    v_max: float = 1.0
    yaw_rate_max: float = 1.0
    dynamics_kwargs: Mapping[str, Any] = field(default_factory=dict)
    task_config: TaskConfig = None  # type: ignore[assignment]  # resolved in __post_init__
    world_config: WorldConfig = None  # type: ignore[assignment]  # resolved in __post_init__
    task_version: int = 0
    curriculum: StartCurriculum | Mapping[str, Any] | None = None
    start_noise: float = 0.0
    scenario_generator: ScenarioGenerator | None = None
    generator_kwargs: Mapping[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None
    render_mode: str | None = None
    render_size: tuple[int, int] = (640, 480)
    horizon: InitVar[int | None] = None

    def __post_init__(self, horizon: int | None) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        if self.task_version not in (0, 1) or isinstance(self.task_version, bool):
            raise ValueError(f"task_version must be 0 or 1, got {self.task_version!r}")
        put("task_version", int(self.task_version))
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"unknown dynamics {self.dynamics!r}; known: {DYNAMICS}")
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        if self.dynamics == "kinematic3d" and self.drive != "holonomic":
            raise ValueError(f"drive={self.drive!r} applies to dynamics='planar' only")
        for name in ("dt", "v_max", "yaw_rate_max"):
            put(name, _positive(name, getattr(self, name)))
        put("dynamics_kwargs", _mapping("dynamics_kwargs", self.dynamics_kwargs))
        own = sorted(set(self.dynamics_kwargs) & {"dt", "v_max", "yaw_rate_max", "drive"})
        if own:
            raise ValueError(f"dynamics_kwargs: {own} are env arguments of their own; pass them so")
        _check_dynamics_kwargs(self.dynamics_kwargs)
        steps = self.max_episode_steps
        if steps is not None:
            if isinstance(steps, bool) or not _is_number(steps) or int(steps) != steps or steps < 1:
                raise ValueError(
                    "the episode length (max_cycles, max_episode_steps) must be an integer "
                    f">= 1, got {steps!r}"
                )
            put("max_episode_steps", int(steps))
        if horizon is None and self.task_version == 1:
            horizon = self.max_episode_steps  # None: resolve_task_config takes GCM-v1's
        task_config, moved = _split_sensor_keys(self.task_config)
        put("task_config", resolve_task_config(task_config, self.task_version, horizon))
        put("world_config", resolve_world_config(self.world_config, moved))
        put("start_noise", check_start_noise(self.start_noise))
        if not (self.curriculum is None or isinstance(self.curriculum, StartCurriculum)):
            if not isinstance(self.curriculum, Mapping):
                resolve_curriculum(self.curriculum)  # raises, naming what it takes
            put("curriculum", dict(self.curriculum))
        put("scenario_generator", resolve_generator(self.scenario_generator))
        put("generator_kwargs", _mapping("generator_kwargs", self.generator_kwargs))
        check_render_mode(self.render_mode, RENDER_MODES)
        try:
            width, height = (int(v) for v in self.render_size)
        except (TypeError, ValueError):
            raise ValueError(
                f"render_size must be (width, height) in pixels, got {self.render_size!r}"
            ) from None
        if self.render_mode is not None:  # frames will be drawn: a sane size (one line if not)
            from gcm_env.render import check_render_size

            width, height = check_render_size(*self.render_size)
        put("render_size", (width, height))

    @classmethod
    def of(cls, settings: EnvSettings | None, kwargs: Mapping[str, Any], who: str) -> EnvSettings:
        """``settings`` itself, or the settings of an adapter's keyword arguments ``kwargs``
        (``TypeError`` naming ``who`` for an unknown one, or for both given)."""
        if settings is not None:
            if kwargs:
                raise TypeError(
                    f"{who}: pass settings= alone or keyword arguments, not both (got "
                    f"{sorted(kwargs)})"
                )
            if not isinstance(settings, EnvSettings):
                raise TypeError(f"{who}: settings must be an EnvSettings, got {type(settings)}")
            return settings
        known = {f.name for f in fields(cls)} | {"horizon"}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise TypeError(
                f"{who} got unexpected keyword arguments {unknown}; known: {sorted(known)}"
            )
        return cls(**kwargs)

    def make_curriculum(self) -> StartCurriculum | None:
        """The env's start curriculum: the shared object, or a fresh one from the dict."""
        return resolve_curriculum(self.curriculum)

    def episode_steps(self) -> int:
        """The episode length: ``max_episode_steps``, else that of ``gcm_env/GCM-v*``."""
        if self.max_episode_steps is not None:
            return self.max_episode_steps
        return episode_steps(self.task_version)
