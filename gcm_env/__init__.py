"""gcm-env: planning and learning coordinated motion of robot fleets under generalized
connectivity (GCM).

``import gcm_env`` registers the Gymnasium ids (``gcm_env/Academic-v0`` and the others, see
:mod:`gcm_env.envs.registration`); the environment classes themselves load on first use.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

__version__ = "0.1.0"


# --- numba's cache (before anything imports numba) ------------------------------------------
def _can_write(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _numba_cache_dir() -> str | None:
    """Where numba's cache must go when its own choices fail, or None when they work.

    numba caches beside the sources (``gcm_env/__pycache__``), else in the user's cache folder
    (``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``); with a read-only install and no
    writable home both fail and every ``cache=True`` kernel raises "no locator available" at
    import. Then a per-user folder in the temporary directory is used. ``NUMBA_CACHE_DIR``
    set by the user always wins.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    here = Path(__file__).resolve().parent
    if _can_write(here / "__pycache__"):
        return None
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path("~/.cache").expanduser()) / "numba"
    if _can_write(user):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = Path(tempfile.gettempdir()) / f"gcm-env-numba-{uid}"
    return str(fallback) if _can_write(fallback) else None


_cache = _numba_cache_dir()
if _cache is not None:
    os.environ["NUMBA_CACHE_DIR"] = _cache
    if "numba" in sys.modules:  # imported before us: make it re-read the setting
        from numba.core import config as _numba_config

        _numba_config.reload_config()

# --- the start/goal check of load_scenario(check=True) lives next to the model --------------
from gcm_env.scenario import Scenario as _Scenario  # noqa: E402 - after the cache set-up
from gcm_env.scenario import set_start_goal_check as _set_check  # noqa: E402


def _check_scenario(scenario: _Scenario) -> None:
    from gcm_env.connectivity import check_scenario  # the model (numba) loads on first check

    check_scenario(scenario)


_set_check(_check_scenario)

# --- environments (registration is cheap: the env modules load on first make) ---------------
from gcm_env.envs.registration import register_envs as _register_envs  # noqa: E402 - after the cache set-up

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
