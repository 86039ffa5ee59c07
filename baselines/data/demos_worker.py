"""One expert episode: its record (:class:`EpisodeRecord`), the worker function of ``gcm demos``
(and of the expert benchmark), and the workers' warm-up.

:func:`baselines.data.parallel.run_tasks` runs :func:`record_task` with ``initializer=warm_up``:
the fork server runs one tiny expert episode once, so every compiled kernel of the model, the
dynamics and the planner is already in memory when a worker is forked, and each episode then
costs its own planning and stepping only. Importing this module runs nothing.
"""

from __future__ import annotations

import json
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from baselines.planning.pipeline import PipelineConfig
from baselines.policies.expert import ExpertConfig, ExpertPolicy, install_reference
from gcm_env.atomic import atomic_output
from gcm_env.task import is_violation

__all__ = ["EpisodeRecord", "record_episode", "record_task", "warm_up"]

#: A staged episode file unpacks to at most this many bytes (a long episode is a few MB).
MAX_EPISODE_BYTES = 2**30

_INFO_KEYS = ("lambda2", "cost", "cause", "success", "min_clearance", "goal_distance")


@dataclass
class EpisodeRecord:
    """One expert episode, as recorded by a worker."""

    seed: int
    observations: np.ndarray  # (T + 1, D) float32
    actions: np.ndarray  # (T, A) float32
    rewards: np.ndarray  # (T,)
    terminations: np.ndarray  # (T,) bool
    truncations: np.ndarray  # (T,) bool
    infos: dict[str, np.ndarray]  # each (T + 1,)
    agent_observations: np.ndarray  # (T + 1, N, D_agent) float32
    agent_actions: np.ndarray  # (T, N, a) float32
    success: bool
    violation: bool
    low_lambda2_steps: int
    planning_s: float
    plans: int
    wall_s: float

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def clean(self) -> bool:
        """Successful, violation-free, ``lambda2 >= lambda2_min`` at every step."""
        return self.success and not self.violation and self.low_lambda2_steps == 0

    def save(self, path: Path, identity: Mapping[str, Any] | None = None) -> None:
        """Write the record (an ``.npz``) atomically, with ``identity`` (whose episode it is)."""
        arrays = {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        arrays.update({f"info_{k}": v for k, v in self.infos.items()})
        scalars = {k: v for k, v in vars(self).items() if not isinstance(v, np.ndarray | dict)}
        ident = json.dumps(dict(identity or {}), sort_keys=True)
        with atomic_output(path) as tmp, open(tmp, "wb") as f:
            np.savez(
                f, _scalars=np.asarray(json.dumps(scalars)), _identity=np.asarray(ident), **arrays
            )

    @classmethod
    def load(cls, path: Path, identity: Mapping[str, Any] | None = None) -> EpisodeRecord:
        """Read a record written by :meth:`save`.

        Raises:
            ValueError: the file is damaged, empty, not such a record, or (``identity`` given)
                its identity differs: the reason, in a few words.
        """
        path = Path(path)
        if not path.is_file() or path.is_symlink():
            raise ValueError("not a regular file")
        try:
            with zipfile.ZipFile(path) as zf:
                unpacked = sum(e.file_size for e in zf.infolist())
            if unpacked > MAX_EPISODE_BYTES:
                raise ValueError(f"unpacks to {unpacked:,} bytes")
            with np.load(path, allow_pickle=False) as z:
                own = json.loads(str(z["_identity"])) if "_identity" in z.files else None
                if identity is not None and own != json.loads(json.dumps(dict(identity))):
                    raise _Foreign("written by another run" if own else "no identity")
                scalars = json.loads(str(z["_scalars"]))
                infos = {k[5:]: z[k] for k in z.files if k.startswith("info_")}
                arrays = {k: z[k] for k in z.files if not k.startswith(("info_", "_"))}
        except _Foreign as e:
            raise ValueError(f"not this run's episode ({e})") from None
        except (zipfile.BadZipFile, EOFError, OSError, KeyError, ValueError, TypeError) as e:
            raise ValueError(f"damaged ({type(e).__name__})") from None
        return _checked(cls, scalars, arrays, infos)


class _Foreign(Exception):
    pass


_SCALARS = {"seed": int, "success": bool, "violation": bool, "low_lambda2_steps": int,
            "planning_s": float, "plans": int, "wall_s": float}  # fmt: skip


def _checked(cls, scalars: Any, arrays: dict, infos: dict) -> EpisodeRecord:
    """The record, once its fields, types and lengths agree (else ``ValueError``)."""
    names = {f.name for f in fields(cls)} - {"infos"}
    if not isinstance(scalars, dict) or set(scalars) | set(arrays) != names:
        raise ValueError("damaged (fields)")
    for k, kind in _SCALARS.items():
        v = scalars[k]
        ok = isinstance(v, bool) if kind is bool else isinstance(v, int | float) and (
            kind is float or isinstance(v, int)) and not isinstance(v, bool)  # fmt: skip
        if not ok:
            raise ValueError(f"damaged ({k})")
    if set(infos) != set(_INFO_KEYS):
        raise ValueError("damaged (infos)")
    t = len(arrays["actions"]) if np.ndim(arrays["actions"]) >= 1 else 0
    lengths = {
        "observations": t + 1, "agent_observations": t + 1, "actions": t, "agent_actions": t,
        "rewards": t, "terminations": t, "truncations": t,
    }  # fmt: skip
    for k, n in lengths.items():
        if np.ndim(arrays[k]) < 1 or len(arrays[k]) != n:
            raise ValueError(f"damaged ({k})")
    if t < 1 or any(np.ndim(v) != 1 or len(v) != t + 1 for v in infos.values()):
        raise ValueError("damaged (lengths)")
    ends = np.logical_or(arrays["terminations"], arrays["truncations"])
    if not ends[-1] or ends[:-1].any():
        raise ValueError("damaged (episode end)")
    return cls(**scalars, **arrays, infos=infos)


# ----------------------------------------------------------------------------- one episode

_ENVS: dict[str, Any] = {}  # per worker process: one env per (id, kwargs)


def _env(env_id: str, env_kwargs: Mapping[str, Any]):
    import gymnasium as gym

    import gcm_env  # noqa: F401 - registers the ids

    key = json.dumps([env_id, env_kwargs], sort_keys=True, default=str)
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **dict(env_kwargs))
    return _ENVS[key]


def record_episode(
    env_id: str,
    seed: int,
    *,
    env_kwargs: Mapping[str, Any] | None = None,
    expert: ExpertConfig | None = None,
) -> EpisodeRecord:
    """Run the planner expert for one episode of ``env_id`` reset with ``seed``."""
    t0 = time.perf_counter()
    env = _env(env_id, env_kwargs or {})
    policy = ExpertPolicy(expert)
    obs, info = env.reset(seed=int(seed))
    policy.reset(env, seed=int(seed))
    sim = env.unwrapped.sim
    lam_min = sim.scenario.gcm.lambda2_min
    obs_l, act_l, rew_l, term_l, trunc_l = [obs], [], [], [], []
    agent_obs, agent_act = [sim.task.observe_agents(sim.state, sim.track.connected)], []
    infos: dict[str, list] = {k: [] for k in _INFO_KEYS}
    _append_info(infos, info, lam_min)
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        obs_l.append(obs)
        act_l.append(action)
        rew_l.append(reward)
        term_l.append(terminated)
        trunc_l.append(truncated)
        agent_obs.append(sim.task.observe_agents(sim.state, sim.track.connected))
        agent_act.append(np.asarray(action, dtype=np.float32).reshape(sim.n_robots, -1))
        _append_info(infos, info, lam_min)
    info_arrays = {k: np.asarray(v) for k, v in infos.items()}
    info_arrays["cause"] = info_arrays["cause"].astype("S")
    cause = info.get("termination_cause", "")
    return EpisodeRecord(
        seed=int(seed),
        observations=np.asarray(obs_l, dtype=np.float32),
        actions=np.asarray(act_l, dtype=np.float32),
        rewards=np.asarray(rew_l, dtype=np.float64),
        terminations=np.asarray(term_l, dtype=bool),
        truncations=np.asarray(trunc_l, dtype=bool),
        infos=info_arrays,
        agent_observations=np.asarray(agent_obs, dtype=np.float32),
        agent_actions=np.asarray(agent_act, dtype=np.float32),
        success=bool(info.get("is_success", False)),
        violation=bool(terminated and is_violation(cause)),
        low_lambda2_steps=int(np.sum(info_arrays["cost"][1:] > 0)),
        planning_s=float(policy.planning_s),
        plans=int(policy.plans),
        wall_s=time.perf_counter() - t0,
    )


def _append_info(infos: dict[str, list], info: Mapping[str, Any], lam_min: float) -> None:
    infos["lambda2"].append(float(info["lambda2"]))
    infos["cost"].append(1.0 if float(info["lambda2"]) < lam_min else 0.0)
    infos["cause"].append(str(info.get("termination_cause", "")))
    infos["success"].append(bool(info.get("is_success", False)))
    infos["min_clearance"].append(float(info.get("min_clearance", np.inf)))
    infos["goal_distance"].append(float(info.get("goal_distance", np.nan)))


# ----------------------------------------------------------------------------- the worker


def record_task(task: tuple) -> EpisodeRecord:
    """One episode: ``task = (env_id, env_kwargs, seed, expert_config[, reference])``.

    ``reference``: ``(key, trajectory)`` of :meth:`ExpertPolicy.shared_reference`, planned once
    by the caller for ``reference="shared"`` (a worker whose scenario differs plans its own).
    """
    env_id, env_kwargs, seed, expert = task[:4]
    if len(task) > 4 and task[4] is not None:
        install_reference(*task[4])
    return record_episode(env_id, seed, env_kwargs=env_kwargs, expert=expert)


def warm_up() -> None:
    """One tiny expert episode: loads (or compiles) every kernel an episode needs.

    The ``initializer`` of :func:`~baselines.data.parallel.run_tasks` for :func:`record_task`.
    """
    tiny = ExpertConfig(
        pipeline=PipelineConfig(
            time_limit=None, max_iterations=2_000, neb_iters=1, shortcut_iters=5
        )
    )
    record_episode("gcm_env/Open-v1", 0, env_kwargs={"max_episode_steps": 5}, expert=tiny)
