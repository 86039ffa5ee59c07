"""Stable-Baselines3 ``VecEnv`` over the native vector env, so SB3 trains at batched speed.

``GCMSB3VecEnv("gcm_env/Academic-v1", num_envs=16)`` builds a
:class:`~gcm_env.envs.vector_env.GCMVectorEnv` with same-step autoreset (the registered
kwargs and time limit, plus any keyword given) and speaks SB3's API: ``step`` returns the
observations, float32 rewards, ``dones = terminated | truncated`` and one info dict per sub-env;
a finished sub-env is reset in the same step, its returned observation is the new episode's
first one and the last one is in ``infos[i]["terminal_observation"]``, with
``infos[i]["TimeLimit.truncated"]`` (truncated and not terminated) as SB3's ``DummyVecEnv``
gives them. Seeds follow SB3: ``venv.seed(s)`` then ``reset()`` resets sub-env i with seed
``s + i``, as ``DummyVecEnv`` over ``gymnasium.make`` envs does, and then sub-env i steps
exactly as that per-env path (tests hold them equal on fixed actions).

:func:`make_sb3_vec_env` adds SB3's ``VecMonitor`` (episode returns and lengths for the
logger; SB3's ``rollout/success_rate`` comes from ``info["is_success"]``).

Every id with a native vector env has this path (all but ``RandomForest``, for which
``stable_baselines3.common.env_util.make_vec_env`` remains; the reason is in the
:class:`~gcm_env.envs.vector_env.GCMVectorEnv` docstring).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from gcm_env.envs.vector_env import GCMVectorEnv

__all__ = ["GCMSB3VecEnv", "make_sb3_vec_env"]


def _native(env_id: str, num_envs: int, kwargs: dict[str, Any]) -> GCMVectorEnv:
    """The native vector env of a registered id, with same-step autoreset."""
    try:
        spec = gymnasium.spec(env_id)
    except gymnasium.error.Error as e:
        raise ValueError(f"unknown env id {env_id!r}: {e}") from None
    if spec.vector_entry_point is None:
        raise ValueError(
            f"{env_id} has no native vector env (a generated scenario gives each fleet its own "
            "obstacle field); use SB3's make_vec_env instead"
        )
    merged = {**spec.kwargs, **kwargs}
    merged.setdefault("max_episode_steps", spec.max_episode_steps)
    merged["autoreset_mode"] = AutoresetMode.SAME_STEP
    return GCMVectorEnv(num_envs, **merged)


class GCMSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` fleets stepped in one batch (see the module docstring).

    Args:
        env: a registered id with a native vector env (``gcm_env/Academic-v1``, ...), or a
            :class:`GCMVectorEnv` made with ``autoreset_mode="same_step"``.
        num_envs: sub-envs (ignored when ``env`` is a vector env).
        **kwargs: arguments of :class:`GCMVectorEnv` over the registered ones (e.g.
            ``start_noise``, ``task_config``, ``curriculum``, ``max_episode_steps``).

    ``get_attr`` / ``set_attr`` / ``env_method`` reach the one native env that all sub-envs
    share (``env_method("set_curriculum_difficulty", 0.5)`` sets the knob once for all).
    """

    def __init__(self, env: str | GCMVectorEnv, num_envs: int = 1, **kwargs: Any) -> None:
        if isinstance(env, GCMVectorEnv):
            if kwargs:
                raise ValueError(f"keyword arguments {sorted(kwargs)} need an env id, not an env")
            if env.autoreset_mode is not AutoresetMode.SAME_STEP:
                raise ValueError(
                    "GCMSB3VecEnv needs a GCMVectorEnv with autoreset_mode='same_step'"
                )
            venv = env
        else:
            venv = _native(str(env), int(num_envs), dict(kwargs))
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ SB3 API

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        first = self._options[0]
        if any(o != first for o in self._options[1:]):
            raise ValueError("GCMSB3VecEnv takes one options dict for all sub-envs")
        obs, info = self.venv.reset(seed=seeds, options=dict(first) or None)
        self.reset_infos = self._split(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async()")
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos = self._split(info, truncated & ~terminated)
        if dones.any():
            final = info["final_obs"]
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final[i]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """A frame of sub-env 0 (the native env renders that one), in a 1-list."""
        frames = self.venv.render()
        return [] if frames is None else list(frames)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ extras

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        """The native env's start-curriculum knob, in [0, 1]."""
        self.venv.set_curriculum_difficulty(difficulty)

    def _split(
        self, info: dict[str, Any], time_limit: np.ndarray | None = None
    ) -> list[dict[str, Any]]:
        """The native env's batched info as one dict per sub-env (masks dropped): Python
        scalars for the per-fleet entries, row views for the per-robot arrays, and SB3's
        ``"TimeLimit.truncated"`` from ``time_limit`` (B,) when given. One pass over the rows:
        at hundreds of sub-envs this runs every step, beside the batched physics."""
        keys: list[str] = []
        columns: list[list] = []
        for key, value in info.items():
            if key.startswith("_") or key == "final_obs":
                continue
            keys.append(key)
            columns.append(value.tolist() if value.ndim == 1 else list(value))
        if time_limit is not None:
            keys.append("TimeLimit.truncated")
            columns.append(time_limit.tolist())
        return [dict(zip(keys, row)) for row in zip(*columns)]  # noqa: B905 - equal lengths


def make_sb3_vec_env(
    env_id: str, num_envs: int = 8, *, seed: int | None = None, monitor: bool = True, **kwargs
) -> VecEnv:
    """A :class:`GCMSB3VecEnv` of ``env_id`` (seeded: the first reset gives sub-env i the
    seed ``seed + i``), wrapped in SB3's ``VecMonitor`` when ``monitor``."""
    venv: VecEnv = GCMSB3VecEnv(env_id, num_envs, **kwargs)
    if seed is not None:
        venv.seed(seed)
    if monitor:
        venv = VecMonitor(venv)
    return venv
