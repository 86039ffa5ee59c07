"""TorchRL env over the GCM vector envs: B fleets, one ``"agents"`` group, as ``VmasEnv``.

``gcm_env.torchrl_env("gcm_env/Academic-v1", num_envs=64)`` returns a
:class:`GcmTorchEnv` with ``batch_size=[num_envs]``. Its specs (what BenchMARL and TorchRL's
multi-agent losses expect):

| key | shape | content |
|---|---|---|
| ``("agents", "observation")`` | (B, N, agent_obs_dim) | each robot's own (PettingZoo's) |
| ``("agents", "action")`` | (B, N, action_dim) | each robot's action in [-1, 1] |
| ``("agents", "reward")`` | (B, N, 1) | the team reward, given to every robot |
| ``("agents", "done" / "terminated" / "truncated")`` | (B, N, 1) | the fleet's flags, per robot |
| ``("agents", "info", "is_success" / "cost")`` | (B, N, 1) | those two infos |
| ``"state"`` | (B, obs_dim) | the centralised observation (for critics) |
| ``"done" / "terminated" / "truncated"`` | (B, 1) | the fleet's flags |

Episodes end for all robots together. A fleet that ends is put back at a start only by
``reset`` with ``"_reset"`` (TorchRL's collectors and ``rollout`` do this), from its own
generator: ``set_seed(s)`` reseeds sub-env i with ``s + i`` at once (a reset, as TorchRL's Gym
and PettingZoo wrappers do), so the episodes that follow are those of a ``GCMEnv`` reset with
``seed=s + i`` and then without a seed. Ids with a native vector env run over it (one batched
simulation); the others (``RandomForest``: every fleet its own map) over gymnasium's
``SyncVectorEnv`` of single envs, which steps them in turn (the same episodes as the single
env; several times faster per frame than TorchRL's ``PettingZooWrapper`` over
``gcm_env.parallel_env`` in a ``SerialEnv``, which stays the path for users who come from
PettingZoo).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from gcm_env.envs.registration import register_envs

__all__ = ["GROUP", "GcmTorchEnv", "torchrl_env"]

# The ids, registered here too: gcm_env registers them when gymnasium is imported, and an
# import through torchrl's or BenchMARL's lazy checks can slip past that hook (idempotent).
register_envs()

#: The one agent group; every robot is in it.
GROUP = "agents"
_FLAGS = ("done", "terminated", "truncated")
_INFO = ("is_success", "cost")


class _Fleets:
    """The batch of fleets under :class:`GcmTorchEnv`: a gymnasium vector env ``vec`` and the
    few members the TorchRL env reads of it (set by the subclasses)."""

    vec: Any
    n_robots: int
    action_dim: int
    agent_obs_dim: int
    obs_dim: int
    max_episode_steps: int | None

    def reset(self, *, seed=None, options=None):
        return self.vec.reset(seed=seed, options=options)

    def step(self, actions: np.ndarray):
        return self.vec.step(actions)

    def close(self) -> None:
        self.vec.close()


class _SyncFleets(_Fleets):
    """``num_envs`` single envs in gymnasium's ``SyncVectorEnv`` (next-step autoreset, as the
    native vector env), for ids without a native vector env (``RandomForest``: every fleet
    flies its own map), with the few members :class:`GcmTorchEnv` reads of the native one.

    Sub-env ``i`` is ``gymnasium.make(env_id, **env_kwargs)``, reset with ``seed + i``: the
    episodes of the single env. Its fleet size cannot change between episodes (``GCMEnv``
    refuses a generator that draws another), so the TorchRL specs hold."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict[str, Any]) -> None:
        from functools import partial

        from gymnasium.vector import AutoresetMode, SyncVectorEnv

        make = partial(gymnasium.make, env_id, disable_env_checker=True, **env_kwargs)
        self.vec = SyncVectorEnv([make] * num_envs, autoreset_mode=AutoresetMode.NEXT_STEP)
        self.envs = [e.unwrapped for e in self.vec.envs]
        first = self.envs[0]
        self.n_robots = int(first.scenario.n_robots)
        self.action_dim = int(first.sim.dynamics.action_dim)
        self.agent_obs_dim = int(first.sim.task.agent_obs_dim)
        self.obs_dim = int(first.sim.task.obs_dim)
        self.max_episode_steps = self.vec.envs[0].spec.max_episode_steps
        self._action_shape = (num_envs, self.n_robots * self.action_dim)

    def observe_agents(self) -> np.ndarray:
        return np.stack(
            [f.sim.task.observe_agents(f.sim.state, f.sim.track.connected) for f in self.envs]
        )

    @property
    def curriculum(self):
        return self.envs[0].curriculum

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        for f in self.envs:
            f.set_curriculum_difficulty(difficulty)

    def drop_curriculum(self) -> None:
        for f in self.envs:
            f.curriculum = None

    def step(self, actions: np.ndarray):
        return self.vec.step(np.asarray(actions, dtype=np.float32).reshape(self._action_shape))


class _NativeFleets(_Fleets):
    """The native vector env (:class:`~gcm_env.envs.vector_env.GCMVectorEnv`)."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict[str, Any]) -> None:
        self.vec = gymnasium.make_vec(
            env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs
        )
        self.n_robots = int(self.vec.scenario.n_robots)
        self.action_dim = int(self.vec.dynamics.action_dim)
        self.agent_obs_dim = int(self.vec.task.agent_obs_dim)
        self.obs_dim = int(self.vec.task.obs_dim)
        self.max_episode_steps = self.vec.max_episode_steps

    def observe_agents(self) -> np.ndarray:
        # the per-robot rows of the world state the vector env has just measured
        return self.vec.task.observe_agents(self.vec._state, self.vec._track.connected)

    @property
    def curriculum(self):
        return self.vec.curriculum

    def set_curriculum_difficulty(self, difficulty: float) -> None:
        self.vec.set_curriculum_difficulty(difficulty)

    def drop_curriculum(self) -> None:
        self.vec.curriculum = None


def _fleets(env_id: str, num_envs: int, env_kwargs: dict[str, Any]) -> _Fleets:
    """The batch of fleets: the native vector env where the id has one, else sync."""
    if gymnasium.spec(env_id).vector_entry_point is None:
        return _SyncFleets(env_id, num_envs, env_kwargs)
    return _NativeFleets(env_id, num_envs, env_kwargs)


class GcmTorchEnv(EnvBase):
    """TorchRL ``EnvBase`` over :class:`~gcm_env.envs.vector_env.GCMVectorEnv`, or over
    gymnasium's ``SyncVectorEnv`` for ids without one (see the module docstring for the
    specs). ``vec`` is that gymnasium vector env."""

    batch_locked = True

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        *,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        **env_kwargs: Any,
    ) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        b = int(num_envs)
        super().__init__(device=device, batch_size=torch.Size([b]))
        self.env_id = env_id
        self.fleets = _fleets(env_id, b, env_kwargs)
        self.vec = self.fleets.vec  # the gymnasium vector env below
        self.n_agents = n = self.fleets.n_robots
        self.agent_names = [f"robot_{i}" for i in range(n)]
        self.group_map = {GROUP: list(self.agent_names)}
        self.max_steps = self.fleets.max_episode_steps
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    def _make_specs(self) -> None:
        b, n, dev = self.batch_size[0], self.n_agents, self.device
        fleets = self.fleets
        act_dim = fleets.action_dim
        flag = {k: Categorical(2, shape=(b, n, 1), dtype=torch.bool, device=dev) for k in _FLAGS}
        info = Composite(
            {k: Unbounded((b, n, 1), dtype=torch.float32, device=dev) for k in _INFO},
            shape=(b, n),
            device=dev,
        )
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    observation=Bounded(-1.0, 1.0, (b, n, fleets.agent_obs_dim), device=dev),
                    info=info,
                    shape=(b, n),
                    device=dev,
                ),
                "state": Bounded(-1.0, 1.0, (b, fleets.obs_dim), device=dev),
            },
            shape=(b,),
            device=dev,
        )
        self.action_spec = Composite(
            {
                GROUP: Composite(
                    action=Bounded(-1.0, 1.0, (b, n, act_dim), device=dev),
                    shape=(b, n),
                    device=dev,
                )
            },
            shape=(b,),
            device=dev,
        )
        self.reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded((b, n, 1), device=dev), shape=(b, n), device=dev)},
            shape=(b,),
            device=dev,
        )
        root = {k: Categorical(2, shape=(b, 1), dtype=torch.bool, device=dev) for k in _FLAGS}
        self.done_spec = Composite(
            {**root, GROUP: Composite(flag, shape=(b, n), device=dev)}, shape=(b,), device=dev
        )

    # ------------------------------------------------------------------ helpers

    def _output(
        self,
        central: np.ndarray,
        info: dict[str, Any],
        terminated: np.ndarray,
        truncated: np.ndarray,
        reward: np.ndarray | None = None,
    ) -> TensorDictBase:
        """The step output (a reset's without ``reward``); the per-robot rows come from the
        world state the vector env has just measured.

        Each entry is made in numpy (a fleet's value repeated over its robots) and handed to
        torch without a copy: TorchRL's collectors call this on every step and on almost every
        step's partial reset, where a torch op or a TensorDict ``set`` per entry costs more than
        the numpy arithmetic."""
        b, n, dev = self.batch_size[0], self.n_agents, self.device

        def per_robot(x: np.ndarray, dtype) -> torch.Tensor:
            rows = np.repeat(np.asarray(x, dtype=dtype).reshape(b, 1, 1), n, axis=1)
            return torch.from_numpy(rows).to(dev)

        flags = {"done": terminated | truncated, "terminated": terminated, "truncated": truncated}
        agents = self.fleets.observe_agents()  # (B, N, agent_obs_dim)
        group: dict[str, Any] = {
            "observation": torch.as_tensor(agents, dtype=torch.float32, device=dev),
            "info": {k: per_robot(info[k], np.float32) for k in _INFO},
        }
        group.update({k: per_robot(v, np.bool_) for k, v in flags.items()})
        if reward is not None:
            group["reward"] = per_robot(reward, np.float32)
        root: dict[str, Any] = {
            k: torch.from_numpy(np.asarray(v, dtype=np.bool_).reshape(b, 1)).to(dev)
            for k, v in flags.items()
        }
        root["state"] = torch.as_tensor(central, dtype=torch.float32, device=dev)
        root[GROUP] = TensorDict(group, batch_size=(b, n), device=dev)
        return TensorDict(root, batch_size=self.batch_size, device=dev)

    # ------------------------------------------------------------------ EnvBase

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        b = self.batch_size[0]
        mask = None
        if tensordict is not None:
            reset = tensordict.get("_reset", None)
            if reset is None:
                reset = tensordict.get((GROUP, "_reset"), None)
                reset = None if reset is None else reset.reshape(b, -1).any(-1, keepdim=True)
            if reset is not None:
                mask = reset.reshape(b).cpu().numpy().astype(bool)
        if mask is None or mask.all():
            central, info = self.fleets.reset()
        else:
            central, info = self.fleets.reset(options={"reset_mask": mask})
        false = np.zeros(b, dtype=bool)
        return self._output(central, info, false, false)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        central, reward, terminated, truncated, info = self.fleets.step(action)
        return self._output(central, info, terminated, truncated, reward)

    def _set_seed(self, seed: int | None) -> None:
        # As TorchRL's Gym and PettingZoo wrappers: reseed at once by a reset (sub-env i with
        # seed + i, as GCMVectorEnv.reset); the next reset() draws the following episodes.
        self.fleets.reset(seed=None if seed is None else int(seed))

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.fleets.close()
        super().close(raise_if_closed=raise_if_closed)


def torchrl_env(env_id: str, num_envs: int = 1, **env_kwargs: Any) -> GcmTorchEnv:
    """The TorchRL env of ``env_id`` with ``num_envs`` fleets (``device=`` and ``seed=`` are
    :class:`GcmTorchEnv`'s; the other keywords go to ``gymnasium.make_vec``, or to
    ``gymnasium.make`` for each fleet of an id without a native vector env)."""
    return GcmTorchEnv(env_id, num_envs, **env_kwargs)
