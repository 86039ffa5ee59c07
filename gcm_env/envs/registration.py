"""Gymnasium and PettingZoo ids of the GCM environments.

``import gcm_env`` calls :func:`register_on_import`, so ``gymnasium.make("gcm_env/Academic-v0")``
works after it, whichever of the two was imported first. Gymnasium 1.x no longer loads plugins
from package entry points, and a core import (``gcm_env.scenario``) must load neither Gymnasium
nor PettingZoo, so the ids are registered at once where the library is already imported, else
right after its import (:mod:`gcm_env.envs.after_import`). Without ``import gcm_env``,
``gymnasium.make("gcm_env:gcm_env/Academic-v0")`` imports the package itself. The same ids are
registered in PettingZoo's registries (``pettingzoo.make("parallel", id)`` gives the
:class:`~gcm_env.envs.parallel_env.GCMParallelEnv`, ``pettingzoo.make("aec", id)`` its AEC
form), with ``max_cycles`` equal to ``max_episode_steps``.

| id | scenario | dynamics | max_episode_steps v0 / v1 | native vector env |
|---|---|---|---|---|
| ``gcm_env/Academic-v*`` | ``academic`` | ``kinematic3d`` | 1000 / 1000 | yes |
| ``gcm_env/Forest-v*`` | ``forest`` | ``kinematic3d`` | 800 / 2000 | yes |
| ``gcm_env/Open-v*`` | ``open`` (no obstacles) | ``kinematic3d`` | 400 / 1000 | yes |
| ``gcm_env/Corridor-v*`` | ``corridor`` (ladder rung) | ``kinematic3d`` | 1000 / 1000 | yes |
| ``gcm_env/WallGap-v*`` | ``wall_gap`` (ladder rung) | ``kinematic3d`` | 1000 / 1000 | yes |
| ``gcm_env/RandomForest-v*`` | generated at each reset | ``kinematic3d`` | 800 / 2000 | no |
| ``gcm_env/PlanarAcademic-v*`` | ``planar_academic`` | ``planar``, holonomic | 900 / 1000 | yes |
| ``gcm_env/PlanarAcademicDiffDrive-v*`` | ``planar_academic`` | diff drive | 1600 / 1600 | yes |
| ``gcm_env/PlanarWarehouse-v*`` | ``warehouse`` | ``planar``, holonomic | 850 / 1000 | yes |
| ``gcm_env/GCM-v*`` | ``scenario=`` name or path | any | 1000 / 2000 | yes |

The limits fit the planner expert (:mod:`baselines.policies.expert`): on every id it was measured
on, at least 1.5 times its 95th-percentile episode length (docs/results.md); the v0 limits were
raised to that when the expert came (v0 had 300 to 600 steps, too short for it). Every id also
exists as ``-v1``: the same scenario and dynamics with the learnable task (``task_version=1``,
:meth:`gcm_env.task.TaskConfig.v1`, whose ``horizon`` is the id's time limit). The reward bound
of v1 holds for episodes of at most ``horizon`` steps: with a longer ``max_episode_steps`` pass
``horizon`` too, e.g. ``gymnasium.make("gcm_env/Academic-v1", max_episode_steps=3000,
horizon=3000)``. Every id but ``RandomForest`` has the native vector env (``RandomForest`` has
one obstacle field per fleet: see :class:`~gcm_env.envs.vector_env.GCMVectorEnv`).

``RandomForest-v*`` draws a new :func:`gcm_env.generate.generate_forest` scenario (4 robots)
from the env's ``np_random`` at every reset. ``GCM-v*`` defaults to ``academic``.
"""

from __future__ import annotations

from gcm_env.envs.after_import import call_after_import

__all__ = [
    "ENV_IDS",
    "register_envs",
    "register_gymnasium",
    "register_on_import",
    "register_pettingzoo",
]

_ENTRY = "gcm_env.envs.gym_env:GCMEnv"
_VECTOR = "gcm_env.envs.vector_env:GCMVectorEnv"
_PZ_PARALLEL = "gcm_env.envs.parallel_env:parallel_env"
_PZ_AEC = "gcm_env.envs.parallel_env:env"

# The one table of the ids: name -> (kwargs, v0 max_episode_steps, v1 max_episode_steps,
# has a native vector env). Every limit of an id the planner expert was measured on is at least
# 1.5 times its 95th-percentile episode length there (docs/results.md, "The planner as an
# expert"; benchmarks/bench_expert.py).
_TABLE: dict[str, tuple[dict, int, int, bool]] = {
    "Academic": ({"scenario": "academic"}, 1000, 1000, True),
    "Forest": ({"scenario": "forest"}, 800, 2000, True),
    "Open": ({"scenario": "open"}, 400, 1000, True),
    # the difficulty ladder's rungs between Open and Academic (docs/rl.md)
    "Corridor": ({"scenario": "corridor"}, 1000, 1000, True),
    "WallGap": ({"scenario": "wall_gap"}, 1000, 1000, True),
    "RandomForest": (
        {"scenario_generator": "forest", "generator_kwargs": {"n_robots": 4}},
        800,
        2000,
        False,
    ),
    "PlanarAcademic": (
        {"scenario": "planar_academic", "dynamics": "planar", "drive": "holonomic"},
        900,
        1000,
        True,
    ),
    "PlanarAcademicDiffDrive": (
        {"scenario": "planar_academic", "dynamics": "planar", "drive": "diff_drive"},
        1600,
        1600,
        True,
    ),
    "PlanarWarehouse": (
        {"scenario": "warehouse", "dynamics": "planar", "drive": "holonomic"},
        850,
        1000,
        True,
    ),
    "GCM": ({}, 1000, 2000, True),
}


def _specs() -> dict[str, tuple[dict, int, bool]]:
    """id -> (kwargs, max_episode_steps, has a native vector env), for v0 and v1."""
    out: dict[str, tuple[dict, int, bool]] = {}
    for name, (kwargs, steps0, _, vector) in _TABLE.items():
        out[f"gcm_env/{name}-v0"] = (dict(kwargs), steps0, vector)
    for name, (kwargs, _, steps1, vector) in _TABLE.items():
        out[f"gcm_env/{name}-v1"] = (
            {**kwargs, "task_version": 1, "horizon": steps1},
            steps1,
            vector,
        )
    return out


_SPECS = _specs()

#: Every id this module registers.
ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def episode_steps(task_version: int, name: str = "GCM") -> int:
    """The episode length of id ``gcm_env/{name}-v{task_version}``, from the table above.

    The default name is ``GCM``, whose kwargs are none: a bare ``GCMEnv()``,
    ``GCMParallelEnv()`` or ``GCMVectorEnv()`` is that id, so its ``max_cycles`` and its v1
    ``horizon`` default to this number (1000 in v0, 2000 in v1) as ``gymnasium.make`` would.
    """
    if task_version not in (0, 1):
        raise ValueError(f"task_version must be 0 or 1, got {task_version!r}")
    if name not in _TABLE:
        raise ValueError(f"unknown env name {name!r}; known: {sorted(_TABLE)}")
    return _TABLE[name][1 + task_version]


def register_gymnasium() -> None:
    """Register every GCM id with Gymnasium (idempotent; imports it)."""
    import gymnasium

    for env_id, (kwargs, steps, vector) in _SPECS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=_ENTRY,
            vector_entry_point=_VECTOR if vector else None,
            max_episode_steps=steps,
            kwargs=kwargs,
            # Gymnasium 1.4's PassiveEnvChecker marks its first reset checked before calling
            # it: when that reset raises (an invalid "start" option), its saved data stays None
            # and the next step fails inside gymnasium (TypeError: cannot unpack None). The
            # full check_env runs on every id in tests/test_envs.py instead.
            disable_env_checker=True,
        )


def register_pettingzoo() -> None:
    """Register every GCM id with PettingZoo, parallel and AEC (idempotent; imports it)."""
    import pettingzoo

    if not hasattr(pettingzoo, "register"):  # pragma: no cover - PettingZoo < 1.27
        return
    for env_id, (kwargs, steps, _) in _SPECS.items():
        for kind, entry, registry in (
            ("parallel", _PZ_PARALLEL, pettingzoo.parallel_registry),
            ("aec", _PZ_AEC, pettingzoo.aec_registry),
        ):
            if env_id not in registry:
                pettingzoo.register(kind, env_id, entry, max_cycles=steps, kwargs=dict(kwargs))


def register_envs() -> None:
    """Register every GCM id with Gymnasium and, if installed, PettingZoo, now (idempotent)."""
    register_gymnasium()
    try:
        register_pettingzoo()
    except ImportError:  # pragma: no cover - pettingzoo is a dependency
        pass


def register_on_import() -> None:
    """Register with Gymnasium and PettingZoo each now if imported, else once it is imported:
    what ``import gcm_env`` does, loading neither library itself."""
    call_after_import("gymnasium", register_gymnasium)
    call_after_import("pettingzoo", register_pettingzoo)
