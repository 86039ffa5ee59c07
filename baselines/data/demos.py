"""Demonstration datasets: the planner expert's episodes as a Minari dataset (``gcm demos``).

Episode ``k`` of a run is reset with seed ``S + k`` and planned with that seed
(:class:`baselines.policies.expert.ExpertPolicy`), so the episodes do not depend on the number of
workers or the backend. Each episode runs in a worker (:func:`baselines.data.parallel.run_tasks`:
local processes, or Ray; :mod:`baselines.data.demos_worker`) and comes back as an
:class:`EpisodeRecord`; the main process writes it at
once to a staging folder, so an interrupted run keeps every finished episode and the same
command resumes it. When every episode is in, the kept ones (successful, violation-free and
``lambda2 >= lambda2_min`` at every step, unless ``keep_failures``) become the Minari dataset
``ROOT/ID`` (built beside it and renamed into place), with:

* ``observations``, ``actions``, ``rewards``, ``terminations``, ``truncations`` of the
  Gymnasium env (``dataset.recover_environment()`` rebuilds it, kwargs included);
* ``infos`` with one entry per observation (the reset's first): ``lambda2``, ``cost`` (1.0 when
  ``lambda2 < lambda2_min``, the Safety-Gymnasium convention), ``cause`` (bytes: ``b""`` while
  running, else the termination cause), ``success``, ``min_clearance``, ``goal_distance``;
* metadata key ``gcm_env`` (in the dataset's ``metadata.json``, also
  ``dataset.storage.metadata["gcm_env"]``): package version, env id and kwargs, seeds, expert
  and planner parameters, and per episode its seed, success and violation flags;
* ``ROOT/ID/per_robot.npz``: the per-robot (PettingZoo) view of the same episodes, see
  :data:`PER_ROBOT_LAYOUT`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policies.expert import ExpertConfig, ExpertPolicy
from gcm_env.atomic import atomic_output, atomic_write_text

__all__ = [
    "PER_ROBOT_LAYOUT",
    "DemoSummary",
    "EpisodeRecord",
    "make_demos",
    "record_episode",
    "load_per_robot",
]

#: The arrays of ``per_robot.npz`` (E episodes, T_k steps each, N robots).
PER_ROBOT_LAYOUT: dict[str, str] = {
    "observations": "(sum_k (T_k + 1), N, D_obs) float32: each robot's PettingZoo observation, "
    "episode after episode, each episode's reset observation first",
    "actions": "(sum_k T_k, N, A) float32: each robot's action in [-1, 1]",
    "rewards": "(sum_k T_k,) float64: the team reward",
    "episode_lengths": "(E,) int64: T_k",
    "episode_seeds": "(E,) int64: reset seed of each episode",
    "episode_ids": "(E,) int64: the episode's id in the Minari dataset",
    "agents": "(N,) str: the PettingZoo agent names, in robot order",
}

_STAGING = ".gcm-demos-staging"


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

    def save(self, path: Path) -> None:
        arrays = {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        arrays.update({f"info_{k}": v for k, v in self.infos.items()})
        scalars = {k: v for k, v in vars(self).items() if not isinstance(v, np.ndarray | dict)}
        with atomic_output(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, _scalars=np.asarray(json.dumps(scalars)), **arrays)

    @classmethod
    def load(cls, path: Path) -> EpisodeRecord:
        with np.load(path, allow_pickle=False) as z:
            scalars = json.loads(str(z["_scalars"]))
            infos = {k[5:]: z[k] for k in z.files if k.startswith("info_")}
            arrays = {k: z[k] for k in z.files if not k.startswith(("info_", "_"))}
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
    agent_obs, agent_act = [sim.task.observe_agents(sim.state)], []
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
        agent_obs.append(sim.task.observe_agents(sim.state))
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
        violation=bool(terminated and cause not in ("success", "")),
        low_lambda2_steps=int(np.sum(info_arrays["cost"][1:] > 0)),
        planning_s=float(policy.planning_s),
        plans=int(policy.plans),
        wall_s=time.perf_counter() - t0,
    )


_INFO_KEYS = ("lambda2", "cost", "cause", "success", "min_clearance", "goal_distance")


def _append_info(infos: dict[str, list], info: Mapping[str, Any], lam_min: float) -> None:
    infos["lambda2"].append(float(info["lambda2"]))
    infos["cost"].append(1.0 if float(info["lambda2"]) < lam_min else 0.0)
    infos["cause"].append(str(info.get("termination_cause", "")))
    infos["success"].append(bool(info.get("is_success", False)))
    infos["min_clearance"].append(float(info.get("min_clearance", np.inf)))
    infos["goal_distance"].append(float(info.get("goal_distance", np.nan)))


# ----------------------------------------------------------------------------- a dataset


@dataclass
class DemoSummary:
    """What a :func:`make_demos` run did."""

    dataset_id: str
    path: Path | None  # the dataset folder (None when interrupted)
    episodes: int  # episodes run (resumed ones included)
    kept: int
    successes: int
    resumed: int  # episodes found finished in the staging folder
    wall_s: float
    interrupted: bool = False


def _manifest(env_id, env_kwargs, seed, episodes, expert: ExpertConfig, keep_failures) -> dict:
    from gcm_env import __version__

    return {
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs),
        "seed": int(seed),
        "episodes": int(episodes),
        "keep_failures": bool(keep_failures),
        "expert": expert.to_dict(),
        "gcm_env_version": __version__,
    }


def dataset_root(root: str | os.PathLike | None) -> Path:
    """Minari's root: ``root``, else ``MINARI_DATASETS_PATH``, else Minari's default.

    Absolute: Minari joins a relative root onto its own data folder when it writes.
    """
    if root is not None:
        return Path(root).absolute()
    if os.environ.get("MINARI_DATASETS_PATH"):
        return Path(os.environ["MINARI_DATASETS_PATH"]).absolute()
    return Path.home() / ".minari" / "datasets"


def check_dataset_id(dataset_id: str) -> None:
    """Minari's id form, ``[NAMESPACE/]NAME-vVERSION``; raises ``ValueError`` naming the id."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except Exception as exc:  # noqa: BLE001 - minari raises several kinds
        raise ValueError(
            f"--dataset-id {dataset_id!r} is not a Minari id (expected NAMESPACE/NAME-vN, "
            f"e.g. gcm/academic-expert-v0): {exc}"
        ) from None
    if ".." in dataset_id.split("/") or dataset_id.startswith("/"):
        raise ValueError(f"--dataset-id {dataset_id!r} must be a relative Minari id")


def make_demos(
    env_id: str,
    *,
    episodes: int,
    dataset_id: str,
    seed: int = 0,
    root: str | os.PathLike | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    expert: ExpertConfig | None = None,
    workers: int | None = None,
    ray: str | bool | None = None,
    keep_failures: bool = False,
    on_episode: Callable[[EpisodeRecord, int, int], None] | None = None,
) -> DemoSummary:
    """Record ``episodes`` expert episodes of ``env_id`` and write the Minari dataset.

    Args:
        env_id: a registered Gymnasium id (``gcm_env/...``).
        episodes: number of episodes run (the kept ones become the dataset).
        dataset_id: the Minari id, e.g. ``gcm/academic-expert-v0``.
        seed: episode ``k`` is reset and planned with seed ``seed + k``.
        root: Minari's root folder (default :func:`dataset_root`).
        env_kwargs: keyword arguments of ``gymnasium.make`` (kept in the env spec).
        expert: the expert's parameters.
        workers, ray: the parallel backend (:func:`baselines.data.parallel.run_tasks`).
        keep_failures: keep failed or violating episodes too (flagged in the metadata and the
            ``success`` info).
        on_episode: called as ``on_episode(record, done, total)`` for every finished episode.

    Raises:
        ValueError: bad input (unknown id, bad kwargs, existing dataset, staging folder of a
            different run), before any episode runs.
        RuntimeError: no episode could be kept, or a worker failed.
    """
    import gymnasium as gym

    import gcm_env  # noqa: F401 - registers the ids
    from baselines.data.demos_worker import record_task
    from baselines.data.parallel import TaskError, TaskTimeout, run_tasks

    t0 = time.perf_counter()
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    check_dataset_id(dataset_id)
    env_kwargs = dict(env_kwargs or {})
    expert = expert if expert is not None else ExpertConfig()
    if env_id not in gym.registry:
        raise ValueError(f"unknown env id {env_id!r}; registered GCM ids: {_gcm_ids()}")
    try:  # bad kwargs fail here, in this process, with gymnasium's message
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{env_id} with --env-kwarg {env_kwargs}: {exc}") from None
    root = dataset_root(root)
    final = root / dataset_id
    if final.exists():
        raise ValueError(f"dataset {dataset_id!r} already exists in {root} (remove {final})")
    manifest = _manifest(env_id, env_kwargs, seed, episodes, expert, keep_failures)
    staging = _staging_dir(root, dataset_id, manifest)

    done: dict[int, EpisodeRecord] = {}
    for k in range(episodes):
        f = staging / f"episode_{k:06d}.npz"
        if f.exists():
            done[k] = EpisodeRecord.load(f)
    resumed = len(done)
    todo = [k for k in range(episodes) if k not in done]
    reference = None
    if expert.reference == "shared" and todo:  # plan it once here, not once per worker
        env = gym.make(env_id, **env_kwargs)
        env.reset(seed=int(seed))
        reference = ExpertPolicy(expert).shared_reference(env)
        env.close()
    tasks = [(env_id, env_kwargs, seed + k, expert, reference) for k in todo]
    interrupted = False
    try:
        for i, result in run_tasks(record_task, tasks, workers=workers, ray=ray):
            k = todo[i]
            if isinstance(result, TaskError | TaskTimeout):
                raise RuntimeError(f"episode {k} (seed {seed + k}) failed in its worker: {result}")
            result.save(staging / f"episode_{k:06d}.npz")
            done[k] = result
            if on_episode is not None:
                on_episode(result, len(done), episodes)
    except KeyboardInterrupt:
        interrupted = True
    if interrupted:
        return DemoSummary(
            dataset_id, None, len(done), 0, _successes(done), resumed, _elapsed(t0), True
        )

    records = [done[k] for k in range(episodes)]
    kept = [r for r in records if keep_failures or r.clean]
    if not kept:
        raise RuntimeError(
            f"none of the {episodes} episodes was successful and violation-free "
            f"(causes: {_causes(records)}); use --keep-failures to keep them anyway"
        )
    env = gym.make(env_id, **env_kwargs)
    _write_dataset(root, dataset_id, kept, env, manifest, records)
    env.close()
    shutil.rmtree(staging, ignore_errors=True)
    _remove_empty_folders(staging.parent, root / _STAGING)
    return DemoSummary(
        dataset_id, final, episodes, len(kept), _successes(done), resumed, _elapsed(t0)
    )


def _elapsed(t0: float) -> float:
    return time.perf_counter() - t0


def _successes(done: Mapping[int, EpisodeRecord]) -> int:
    return sum(r.clean for r in done.values())


def _causes(records) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in records:
        c = r.infos["cause"][-1].decode() or "time limit"
        if r.success and r.low_lambda2_steps:
            c = "success with lambda2 < lambda2_min"
        out[c] = out.get(c, 0) + 1
    return out


def _gcm_ids() -> str:
    from gcm_env.envs.registration import ENV_IDS

    return ", ".join(ENV_IDS)


def _staging_dir(root: Path, dataset_id: str, manifest: dict) -> Path:
    """The staging folder of this run; a folder left by a different run is an error."""
    staging = root / _STAGING / dataset_id
    mfile = staging / "manifest.json"
    if mfile.exists():
        old = json.loads(mfile.read_text())
        if old != json.loads(json.dumps(manifest)):
            diff = sorted(k for k in manifest if old.get(k) != json.loads(json.dumps(manifest[k])))
            raise ValueError(
                f"{staging} holds an interrupted run of {dataset_id!r} with other settings "
                f"({', '.join(diff)}); run the same command to resume it, or remove the folder"
            )
        return staging
    staging.mkdir(parents=True, exist_ok=True)
    atomic_write_text(mfile, json.dumps(manifest, indent=1, default=str))
    return staging


def _remove_empty_folders(path: Path, top: Path) -> None:
    """Remove ``path`` and its parents up to ``top`` (included) while they are empty."""
    for p in (path, *path.parents):
        try:
            p.rmdir()
        except OSError:
            return
        if p == top:
            return


def _write_dataset(root: Path, dataset_id: str, kept, env, manifest: dict, records) -> None:
    """Build the Minari dataset under a temporary root beside ``root`` and rename it in place."""
    import minari
    from minari.data_collector import EpisodeBuffer

    root.mkdir(parents=True, exist_ok=True)
    buffers = [
        EpisodeBuffer(
            id=i,
            seed=r.seed,
            observations=r.observations,
            actions=r.actions,
            rewards=list(r.rewards),
            terminations=list(r.terminations),
            truncations=list(r.truncations),
            infos=r.infos,
        )
        for i, r in enumerate(kept)
    ]
    build_root = Path(tempfile.mkdtemp(prefix=".build-", dir=root / _STAGING))
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(build_root)
    try:
        minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=env.spec,
            eval_env=env.spec,
            algorithm_name="gcm-env planner expert (T-RRT + NEB + shortcut + tracking)",
            author="gcm-env",
            author_email="gcm-env@users.noreply.github.com",
            code_permalink="https://pypi.org/project/gcm-env/",
            description=(
                f"Planner-expert demonstrations on {manifest['env_id']}: episode k reset and "
                f"planned with seed {manifest['seed']} + k. See gcm_env docs, Demonstrations."
            ),
            data_format="hdf5",
        )
        built = build_root / dataset_id
        meta_file = built / "data" / "metadata.json"
        meta = json.loads(meta_file.read_text())
        keep_failures = manifest["keep_failures"]
        meta["gcm_env"] = {
            **manifest,
            "kept_episodes": len(kept),
            "episode_flags": [
                {
                    "seed": r.seed,
                    "kept": keep_failures or r.clean,
                    "success": r.success,
                    "violation": r.violation,
                    "low_lambda2_steps": r.low_lambda2_steps,
                    "steps": r.steps,
                    "planning_s": r.planning_s,
                }
                for r in records
            ],
            "per_robot": "per_robot.npz",
            "per_robot_layout": PER_ROBOT_LAYOUT,
        }
        atomic_write_text(meta_file, json.dumps(meta, default=str))
        _write_per_robot(built / "per_robot.npz", kept, env)
        final = root / dataset_id
        final.parent.mkdir(parents=True, exist_ok=True)
        ns_meta = build_root / dataset_id.rsplit("/", 1)[0] / "namespace_metadata.json"
        if "/" in dataset_id and ns_meta.exists():
            target = final.parent / "namespace_metadata.json"
            if not target.exists():
                shutil.copyfile(ns_meta, target)
        os.rename(built, final)
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous
        shutil.rmtree(build_root, ignore_errors=True)


def _write_per_robot(path: Path, kept, env) -> None:
    n = kept[0].agent_actions.shape[1]
    agents = np.array([f"robot_{i}" for i in range(n)])
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        np.savez(
            f,
            observations=np.concatenate([r.agent_observations for r in kept]),
            actions=np.concatenate([r.agent_actions for r in kept]),
            rewards=np.concatenate([r.rewards for r in kept]),
            episode_lengths=np.array([r.steps for r in kept], dtype=np.int64),
            episode_seeds=np.array([r.seed for r in kept], dtype=np.int64),
            episode_ids=np.arange(len(kept), dtype=np.int64),
            agents=agents,
        )


def load_per_robot(dataset_path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The per-robot view of a dataset folder (``ROOT/ID``) as a dict of arrays."""
    with np.load(Path(dataset_path) / "per_robot.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def dataset_digest(dataset_path: str | os.PathLike) -> str:
    """A digest of a dataset's episodes (observations, actions, rewards, ends, infos, seeds).

    Equal for two runs that recorded the same episodes, whatever the backend or timing (the
    per-episode timings in the metadata are left out).
    """
    import minari

    ds = minari.MinariDataset(Path(dataset_path) / "data")
    h = hashlib.sha256()
    for ep in ds.iterate_episodes():
        for a in (ep.observations, ep.actions, ep.rewards, ep.terminations, ep.truncations):
            h.update(np.ascontiguousarray(a).tobytes())
        for k in sorted(ep.infos):
            h.update(k.encode())
            h.update(np.ascontiguousarray(ep.infos[k]).tobytes())
    per = load_per_robot(dataset_path)
    for k in sorted(per):
        h.update(np.ascontiguousarray(per[k]).tobytes())
    return h.hexdigest()


def _progress_printer(total: int, enabled: bool):
    """An ``on_episode`` callback: a tqdm bar (episodes, success so far, episodes/min)."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="demos", unit="ep", file=sys.stderr)
    state = {"ok": 0, "t0": time.perf_counter(), "n": 0}

    def on_episode(rec: EpisodeRecord, done: int, total_: int) -> None:
        state["ok"] += int(rec.clean)
        state["n"] += 1
        rate = state["n"] / max(time.perf_counter() - state["t0"], 1e-9) * 60
        bar.n = done
        bar.set_postfix_str(f"success {state['ok']}/{state['n']}  {rate:.1f} ep/min")

    return on_episode, bar.close
