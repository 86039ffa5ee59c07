"""gcm-env: planning and learning coordinated motion of robot fleets under generalized
connectivity (GCM).

``import gcm_env`` registers the Gymnasium ids (``gcm_env/Academic-v0`` and the others, see
:mod:`gcm_env.envs.registration`); the environment classes themselves load on first use.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

# --- environments (registration is cheap: the env modules load on first make) ---------------
from gcm_env.envs.registration import register_envs as _register_envs

_register_envs()


def parallel_env(**kwargs: Any):
    """PettingZoo ``ParallelEnv`` of the GCM task, one agent per robot (see
    :class:`gcm_env.envs.parallel_env.GCMParallelEnv` for the arguments)."""
    from gcm_env.envs.parallel_env import parallel_env as _make

    return _make(**kwargs)


def env(**kwargs: Any):
    """PettingZoo AEC env of the GCM task (the parallel env through ``parallel_to_aec``)."""
    from gcm_env.envs.parallel_env import env as _make

    return _make(**kwargs)
