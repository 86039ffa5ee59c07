"""gcm-env: planning and learning coordinated motion of robot fleets under generalized
connectivity (GCM).

``import gcm_env`` registers the Gymnasium and PettingZoo ids (``gcm_env/Academic-v0`` and the
others, see :mod:`gcm_env.envs.registration`): at once where Gymnasium (PettingZoo) is already
imported, else the moment it is, so the core (``gcm_env.scenario``, ``geometry``,
``connectivity``) loads neither. The environment classes themselves load on first use.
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

# --- environments: their ids reach Gymnasium and PettingZoo when those are imported -----------
from gcm_env.envs.registration import register_on_import as _register_on_import  # noqa: E402

_register_on_import()


def parallel_env(**kwargs: Any):
    """PettingZoo ``ParallelEnv`` of the GCM task, one agent per robot (see
    :class:`gcm_env.envs.parallel_env.GCMParallelEnv` for the arguments)."""
    from gcm_env.envs.parallel_env import parallel_env as _make

    return _make(**kwargs)


def env(**kwargs: Any):
    """PettingZoo AEC env of the GCM task (the parallel env through ``parallel_to_aec``)."""
    from gcm_env.envs.parallel_env import env as _make

    return _make(**kwargs)


def torchrl_env(env_id: str, num_envs: int = 1, **env_kwargs: Any):
    """TorchRL env of ``env_id`` over its native vector env (or, for ids without one such as
    ``RandomForest``, over gymnasium's ``SyncVectorEnv``), one ``"agents"`` group (see
    :mod:`gcm_env.torchrl_adapter`; needs the ``marl`` extra; torch loads on first call)."""
    from gcm_env.torchrl_adapter import torchrl_env as _make

    return _make(env_id, num_envs, **env_kwargs)
