"""BenchMARL tasks of the GCM envs, in the style of BenchMARL's own (``VmasTask``).

```python
from benchmarl.algorithms import MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.models import MlpConfig
from gcm_env.benchmarl import GcmTask

experiment = Experiment(
    task=GcmTask.OPEN.get_from_yaml(),
    algorithm_config=MappoConfig.get_from_yaml(),
    model_config=MlpConfig.get_from_yaml(),
    critic_model_config=MlpConfig.get_from_yaml(),
    seed=0,
    config=ExperimentConfig.get_from_yaml(),
)
experiment.run()
```

Each member's config (``conf/task/gcm/NAME.yaml`` beside this file) has ``env_id`` (a
registered ``-v1`` id), ``max_steps`` (its time limit, the evaluation rollout length) and
``env_kwargs`` (passed to the env). Every member runs as
:class:`gcm_env.torchrl_adapter.GcmTorchEnv` (``num_envs`` fleets in one batch): over the native
vector env where the id has one, else (``RANDOMFOREST``: every fleet its own map) over
gymnasium's ``SyncVectorEnv`` of single envs. One group ``"agents"`` and the centralised
``"state"``. Users who come from PettingZoo can build the same task through TorchRL's
``PettingZooWrapper`` with :func:`pettingzoo_torchrl_env` (the same episodes; BenchMARL then
batches it in a ``SerialEnv``, several times slower).

The command line: ``python -m gcm_env.benchmarl.run algorithm=mappo task=gcm/open`` (BenchMARL's
hydra entry point with these tasks registered; every BenchMARL override works).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
from benchmarl.environments import task_config_registry
from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase

import gcm_env
from gcm_env.envs.registration import register_envs
from gcm_env.safe_load import load_yaml
from gcm_env.torchrl_adapter import GROUP, GcmTorchEnv

__all__ = ["CONF_DIR", "GcmTask", "GcmTaskClass", "pettingzoo_torchrl_env"]

# The ids, registered here too: gcm_env registers them when gymnasium is imported, and an
# import through torchrl's or BenchMARL's lazy checks can slip past that hook (idempotent).
register_envs()

#: The hydra config folder (``task/gcm/NAME.yaml``), for ``hydra.searchpath``.
CONF_DIR = Path(__file__).resolve().parent / "conf"
_KEYS = {"env_id", "max_steps", "env_kwargs"}
_INFO_KEYS = ("is_success", "cost")  # the native env's (GcmTorchEnv) infos


def _check_config(config: dict[str, Any], source: str) -> dict[str, Any]:
    """The task config, checked (one line naming the source and key on bad input)."""
    if not isinstance(config, dict):
        raise ValueError(f"{source}: a task config must be a mapping, got {config!r}")
    unknown = sorted(set(config) - _KEYS)
    if unknown:
        raise ValueError(f"{source}: unknown keys {unknown}; known: {sorted(_KEYS)}")
    env_id = config.get("env_id")
    if not isinstance(env_id, str) or env_id not in gymnasium.registry:
        raise ValueError(f"{source}: env_id: not a registered gcm_env id, got {env_id!r}")
    steps = config.get("max_steps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
        raise ValueError(f"{source}: max_steps: must be an integer >= 1, got {steps!r}")
    kwargs = config.get("env_kwargs", {}) or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{source}: env_kwargs: must be a mapping, got {kwargs!r}")
    return {"env_id": env_id, "max_steps": steps, "env_kwargs": dict(kwargs)}


def _numeric_infos(env: Any) -> Any:
    """``env`` with each agent's info cut to the native env's (``is_success``, ``cost`` as
    float32 (1,) arrays): TorchRL's ``PettingZooWrapper`` builds a tensor spec from every info
    and ``termination_cause`` is a string."""
    import numpy as np
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    def cut(infos: dict) -> dict:
        return {
            a: {k: np.array([float(i[k])], dtype=np.float32) for k in _INFO_KEYS}
            for a, i in infos.items()
        }

    class NumericInfos(BaseParallelWrapper):
        def reset(self, seed=None, options=None):
            obs, infos = self.env.reset(seed=seed, options=options)
            return obs, cut(infos)

        def step(self, actions):
            obs, rew, term, trunc, infos = self.env.step(actions)
            return obs, rew, term, trunc, cut(infos)

        def state(self):
            return self.env.state()

    return NumericInfos(env)


def pettingzoo_torchrl_env(
    env_id: str, *, max_steps: int | None = None, seed: int | None = None, device="cpu", **kw
) -> EnvBase:
    """TorchRL's ``PettingZooWrapper`` over ``gcm_env.parallel_env`` for ``env_id`` (its
    registered arguments, ``max_cycles`` = its time limit unless ``max_steps``), one group
    ``"agents"``, with the centralised ``"state"``."""
    from torchrl.envs import PettingZooWrapper

    spec = gymnasium.spec(env_id)
    steps = int(max_steps or spec.max_episode_steps)
    args = {**spec.kwargs, "max_cycles": steps, **kw}
    if args.get("task_version") == 1:
        args["horizon"] = kw.get("horizon", steps)
    env = _numeric_infos(gcm_env.parallel_env(**args))
    return PettingZooWrapper(
        env,
        return_state=True,
        group_map={GROUP: list(env.possible_agents)},
        categorical_actions=True,
        seed=seed,
        device=device,
    )


class GcmTaskClass(TaskClass):
    """How a :class:`GcmTask` member becomes a TorchRL env (BenchMARL's ``TaskClass``)."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        config = _check_config(copy.deepcopy(self.config), f"task gcm/{self.name.lower()}")
        env_id, steps, kwargs = config["env_id"], config["max_steps"], config["env_kwargs"]
        if steps != gymnasium.spec(env_id).max_episode_steps:
            kwargs = {"max_episode_steps": steps, "horizon": steps, **kwargs}
        return lambda: GcmTorchEnv(env_id, num_envs, device=device, seed=seed, **kwargs)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(self.config["max_steps"])

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        for key in list(spec[GROUP].keys()):
            if key != "observation":
                del spec[(GROUP, key)]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched.clone()
        if "info" not in spec[GROUP].keys():
            return None
        del spec["state"]
        for key in list(spec[GROUP].keys()):
            if key != "info":
                del spec[(GROUP, key)]
        return spec

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "gcm"


class GcmTask(Task):
    """The GCM tasks (``GcmTask.OPEN.get_from_yaml()``), easiest rung first."""

    OPEN = None
    CORRIDOR = None
    WALL_GAP = None
    ACADEMIC = None
    FOREST = None
    RANDOMFOREST = None
    PLANAR_ACADEMIC = None
    PLANAR_WAREHOUSE = None

    @staticmethod
    def associated_class():
        return GcmTaskClass

    def get_from_yaml(self, path: str | None = None) -> GcmTaskClass:
        """The task with its config from ``path`` (default: ``conf/task/gcm/NAME.yaml``)."""
        source = path or CONF_DIR / "task" / "gcm" / f"{self.name.lower()}.yaml"
        return self.get_task(config=_check_config(load_yaml(source), str(source)))


# BenchMARL's hydra entry point finds tasks by "env/task" in this registry.
for _task in GcmTask:
    task_config_registry[f"gcm/{_task.name.lower()}"] = _task
