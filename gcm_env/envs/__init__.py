"""RL adapters over the GCM world: Gymnasium, PettingZoo and a native vector env.

* :class:`~gcm_env.envs.gym_env.GCMEnv`: ``gymnasium.Env``, one fleet, centralised observation.
* :class:`~gcm_env.envs.parallel_env.GCMParallelEnv`: PettingZoo ``ParallelEnv``, one agent per
  robot.
* :class:`~gcm_env.envs.vector_env.GCMVectorEnv`: ``gymnasium.vector.VectorEnv`` stepping many
  kinematic fleets at once.
* :class:`~gcm_env.envs.sb3_vec_env.GCMSB3VecEnv`: Stable-Baselines3 ``VecEnv`` over it.
* :class:`~gcm_env.envs.curriculum.StartCurriculum`: starts along a reference path.
* :class:`~gcm_env.envs.settings.EnvSettings`: the frozen settings every adapter is built from
  (its keyword arguments), checked in one place.

The classes load on first use, so importing this package stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gcm_env.envs.registration import ENV_IDS, register_envs

if TYPE_CHECKING:
    from gcm_env.envs.curriculum import StartCurriculum
    from gcm_env.envs.gym_env import GCMEnv
    from gcm_env.envs.parallel_env import GCMParallelEnv
    from gcm_env.envs.sb3_vec_env import GCMSB3VecEnv
    from gcm_env.envs.settings import EnvSettings
    from gcm_env.envs.vector_env import GCMVectorEnv

__all__ = [
    "ENV_IDS",
    "EnvSettings",
    "GCMEnv",
    "GCMParallelEnv",
    "GCMSB3VecEnv",
    "GCMVectorEnv",
    "StartCurriculum",
    "register_envs",
]

_LAZY = {
    "GCMEnv": "gcm_env.envs.gym_env",
    "GCMParallelEnv": "gcm_env.envs.parallel_env",
    "GCMVectorEnv": "gcm_env.envs.vector_env",
    "GCMSB3VecEnv": "gcm_env.envs.sb3_vec_env",
    "StartCurriculum": "gcm_env.envs.curriculum",
    "EnvSettings": "gcm_env.envs.settings",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gcm_env.envs' has no attribute {name!r}")
