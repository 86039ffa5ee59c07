"""TorchRL env over the native vector env: B fleets, one ``"agents"`` group, as ``VmasEnv``.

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
``seed=s + i`` and then without a seed. Ids without a native vector env (``RandomForest``) are
refused: use the PettingZoo path (``PettingZooWrapper(gcm_env.parallel_env(...))``) there.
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


def _native_vector_env(env_id: str, num_envs: int, env_kwargs: dict[str, Any]):
    spec = gymnasium.spec(env_id)
    if spec.vector_entry_point is None:
        raise ValueError(
            f"{env_id} has no native vector env; use the PettingZoo path "
            "(torchrl.envs.PettingZooWrapper(gcm_env.parallel_env(...)))"
        )
    return gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs
    )


class GcmTorchEnv(EnvBase):
    """TorchRL ``EnvBase`` over :class:`~gcm_env.envs.vector_env.GCMVectorEnv` (see the module
    docstring for the specs)."""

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
        self.vec = _native_vector_env(env_id, b, env_kwargs)
        self.n_agents = n = self.vec.scenario.n_robots
        self.agent_names = [f"robot_{i}" for i in range(n)]
        self.group_map = {GROUP: list(self.agent_names)}
        self.max_steps = self.vec.max_episode_steps
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    def _make_specs(self) -> None:
        b, n, dev = self.batch_size[0], self.n_agents, self.device
        task = self.vec.task
        act_dim = int(self.vec.dynamics.action_dim)
        flag = {k: Categorical(2, shape=(b, n, 1), dtype=torch.bool, device=dev) for k in _FLAGS}
        info = Composite(
            {k: Unbounded((b, n, 1), dtype=torch.float32, device=dev) for k in _INFO},
            shape=(b, n),
            device=dev,
        )
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    observation=Bounded(-1.0, 1.0, (b, n, task.agent_obs_dim), device=dev),
                    info=info,
                    shape=(b, n),
                    device=dev,
                ),
                "state": Bounded(-1.0, 1.0, (b, task.obs_dim), device=dev),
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
        agents = self.vec.task.observe_agents(self.vec._state)  # (B, N, agent_obs_dim)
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
            central, info = self.vec.reset()
        else:
            central, info = self.vec.reset(options={"reset_mask": mask})
        false = np.zeros(b, dtype=bool)
        return self._output(central, info, false, false)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        central, reward, terminated, truncated, info = self.vec.step(action)
        return self._output(central, info, terminated, truncated, reward)

    def _set_seed(self, seed: int | None) -> None:
        # As TorchRL's Gym and PettingZoo wrappers: reseed at once by a reset (sub-env i with
        # seed + i, as GCMVectorEnv.reset); the next reset() draws the following episodes.
        self.vec.reset(seed=None if seed is None else int(seed))

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.vec.close()
        super().close(raise_if_closed=raise_if_closed)


def torchrl_env(env_id: str, num_envs: int = 1, **env_kwargs: Any) -> GcmTorchEnv:
    """The TorchRL env of ``env_id`` with ``num_envs`` fleets (``device=`` and ``seed=`` are
    :class:`GcmTorchEnv`'s; the other keywords go to ``gymnasium.make_vec``)."""
    return GcmTorchEnv(env_id, num_envs, **env_kwargs)
