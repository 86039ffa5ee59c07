"""Demonstration datasets: the planner expert's episodes as a Minari dataset (``gcm demos``).

Episode ``k`` of a run is reset with seed ``S + k`` and planned with that seed
(:class:`baselines.policies.expert.ExpertPolicy`), so the episodes do not depend on the number of
workers or the backend. Each episode runs in a worker (:func:`baselines.data.parallel.run_tasks`:
local processes, or Ray; :mod:`baselines.data.demos_worker`) and comes back as an
:class:`EpisodeRecord`; the main process writes it at
once to a staging folder, so an interrupted run keeps every finished episode and the same
command resumes it. One run at a time writes a dataset (a lock on ``ROOT/ID``), and a resumed
run adopts only the staged episodes that carry its identity (seed, settings, code digest).
Ctrl-C, or SIGTERM under :func:`interrupt_on_sigterm`, stops a run cleanly at any point. When
every episode is in, the kept ones (successful, violation-free and ``lambda2 >= lambda2_min``
at every step, unless ``keep_failures``) become the Minari dataset ``ROOT/ID`` (built in the
staging folder and renamed into place), with:

* ``observations``, ``actions``, ``rewards``, ``terminations``, ``truncations`` of the
  Gymnasium env (``dataset.recover_environment()`` rebuilds it, kwargs included);
* ``infos`` with one entry per observation (the reset's first): ``lambda2``, ``cost`` (1.0 when
  ``lambda2 < lambda2_min``, the Safety-Gymnasium convention), ``cause`` (bytes: ``b""`` while
  running, else the termination cause), ``success``, ``min_clearance``, ``goal_distance``;
* metadata key ``gcm_env`` (in the dataset's ``metadata.json``, also
  ``dataset.storage.metadata["gcm_env"]``): package version and code digest
  (:func:`code_digest`), env id and kwargs, seeds, expert and planner parameters, and per
  episode its seed, success and violation flags;
* ``ROOT/ID/per_robot.npz``: the per-robot (PettingZoo) view of the same episodes, see
  :data:`PER_ROBOT_LAYOUT`.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.data.demos_worker import EpisodeRecord, record_episode, record_task, warm_up
from baselines.policies.expert import ExpertConfig, ExpertPolicy
from gcm_env.atomic import atomic_output, atomic_write_text

__all__ = [
    "PER_ROBOT_LAYOUT",
    "SEED_MAX",
    "DemoSummary",
    "EpisodeRecord",
    "Interrupted",
    "check_seeds",
    "code_digest",
    "interrupt_on_sigterm",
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
_LOCK = "lock"  # in ROOT/.gcm-demos-staging/ID: flock'ed by the one writer of ID, holds its pid
_MANIFEST = "manifest.json"

#: Episode seeds are stored as int64 (Minari, ``per_robot.npz``): the last one is at most this.
SEED_MAX = 2**63 - 1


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
    signal: int = 0  # the signal that interrupted the run (SIGINT for Ctrl-C)
    notes: list[str] = field(default_factory=list)  # staged files recomputed, and why


class Interrupted(KeyboardInterrupt):
    """A signal other than Ctrl-C (SIGTERM), turned into an interruption by
    :func:`interrupt_on_sigterm`: the run stops as it does on Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_of(exc: KeyboardInterrupt) -> int:
    """The signal behind an interruption (SIGINT for a plain KeyboardInterrupt)."""
    return int(getattr(exc, "signum", signal.SIGINT))


@contextmanager
def interrupt_on_sigterm() -> Iterator[None]:
    """While active, SIGTERM raises :class:`Interrupted` (main thread only; else a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@functools.cache
def code_digest() -> str:
    """A digest of the source that makes an episode: ``gcm_env``, ``baselines.planning``,
    ``baselines.policies`` and the episode worker. It is in the manifest, so a staged episode
    of other code is never resumed, and a dataset names the code that made it. Computed once
    per process: the code this process runs is the code it loaded."""
    import gcm_env

    here = Path(__file__).resolve()
    base = here.parent.parent  # baselines/
    files: list[tuple[Path, Path]] = []
    for pkg in (Path(gcm_env.__file__).resolve().parent, base / "planning", base / "policies"):
        files += [(f, pkg.parent) for f in pkg.rglob("*.py")]
    files.append((here.parent / "demos_worker.py", base.parent))
    h = hashlib.sha256()
    for f, top in sorted(files):
        h.update(f.relative_to(top).as_posix().encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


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
        "code_digest": code_digest(),
    }


def _digest(manifest: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(manifest, sort_keys=True, default=str).encode()).hexdigest()


def check_seeds(seed: int, episodes: int) -> None:
    """Episode seeds ``seed .. seed + episodes - 1`` must lie in ``[0, SEED_MAX]``."""
    for name, value in (("--seed", seed), ("--episodes", episodes)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"{name} must be a whole number, got {value!r}")
    seed, episodes = int(seed), int(episodes)  # numpy integers would wrap past SEED_MAX
    last = seed + episodes - 1
    if seed < 0 or last > SEED_MAX:
        raise ValueError(
            f"--seed {seed} with --episodes {episodes} uses seeds {seed} to {last}, beyond the "
            f"seed range [0, {SEED_MAX}]; use --seed <= {max(SEED_MAX - episodes + 1, 0)}"
        )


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
    on_note: Callable[[str], None] | None = None,
) -> DemoSummary:
    """Record ``episodes`` expert episodes of ``env_id`` and write the Minari dataset.

    One writer per dataset: ``ROOT/.gcm-demos-staging/ID/lock`` is locked (``flock``) for the
    whole run, and a second run on the same root and id is refused before any work. Each
    staged episode carries its identity (its seed and the digest of the run's manifest:
    settings and code); a resumed run adopts only its own, and recomputes (with a note) any
    staged file that is damaged, empty or another run's.

    Args:
        env_id: a registered Gymnasium id (``gcm_env/...``).
        episodes: number of episodes run (the kept ones become the dataset).
        dataset_id: the Minari id, e.g. ``gcm/academic-expert-v0``.
        seed: episode ``k`` is reset and planned with seed ``seed + k`` (every one of them in
            ``[0, SEED_MAX]``).
        root: Minari's root folder (default :func:`dataset_root`).
        env_kwargs: keyword arguments of ``gymnasium.make`` (kept in the env spec).
        expert: the expert's parameters.
        workers, ray: the parallel backend (:func:`baselines.data.parallel.run_tasks`).
        keep_failures: keep failed or violating episodes too (flagged in the metadata and the
            ``success`` info).
        on_episode: called as ``on_episode(record, done, total)`` for every finished episode.
        on_note: called with each note (a staged file recomputed, and why).

    Returns:
        The summary; ``interrupted`` (and nothing written but the staged episodes) when
        KeyboardInterrupt (Ctrl-C, or SIGTERM under :func:`interrupt_on_sigterm`) stopped it,
        also during the final write.

    Raises:
        ValueError: bad input (unknown id, bad kwargs, seeds out of range, existing dataset,
            another writer, staging folder of a different run or without a manifest), before
            any episode runs.
        RuntimeError: no episode could be kept, or a worker failed.
    """
    import gymnasium as gym

    import gcm_env  # noqa: F401 - registers the ids
    from baselines.data.parallel import TaskError, TaskTimeout, run_tasks

    t0 = time.perf_counter()
    check_seeds(seed, episodes)
    seed, episodes = int(seed), int(episodes)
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
    staging = root / _STAGING / dataset_id
    notes: list[str] = []

    def note(text: str) -> None:
        notes.append(text)
        if on_note is not None:
            on_note(text)

    with _writer_lock(staging, dataset_id, root):
        if final.exists():  # written by a run that ended while this one started
            raise ValueError(f"dataset {dataset_id!r} already exists in {root} (remove {final})")
        _adopt_manifest(staging, dataset_id, manifest)
        _clear_leftovers(staging)
        identity = _digest(json.loads(json.dumps(manifest, default=str)))
        done = _resume(staging, identity, seed, episodes, note)
        resumed = len(done)
        todo = [k for k in range(episodes) if k not in done]

        def summary(path: Path | None, kept: int, stop: KeyboardInterrupt | None = None):
            sig = 0 if stop is None else signal_of(stop)
            return DemoSummary(dataset_id, path, len(done), kept, _successes(done), resumed,
                               _elapsed(t0), stop is not None, sig, notes)  # fmt: skip

        try:
            reference = None
            if expert.reference == "shared" and todo:  # plan it once here, not once per worker
                env = gym.make(env_id, **env_kwargs)
                env.reset(seed=int(seed))
                reference = ExpertPolicy(expert).shared_reference(env)
                env.close()
            tasks = [(env_id, env_kwargs, seed + k, expert, reference) for k in todo]
            results = run_tasks(record_task, tasks, workers=workers, ray=ray, initializer=warm_up)
            for i, result in results:
                k = todo[i]
                if isinstance(result, TaskError | TaskTimeout):
                    raise RuntimeError(
                        f"episode {k} (seed {seed + k}) failed in its worker: {result}"
                    )
                done[k] = result  # counted before a signal held by the save can stop the run
                result.save(_episode_file(staging, k), {"seed": seed + k, "run": identity})
                if on_episode is not None:
                    on_episode(result, len(done), episodes)
        except KeyboardInterrupt as stop:
            return summary(None, 0, stop)

        records = [done[k] for k in range(episodes)]
        kept = [r for r in records if keep_failures or r.clean]
        if not kept:
            raise RuntimeError(
                f"none of the {episodes} episodes was successful and violation-free "
                f"(causes: {_causes(records)}); use --keep-failures to keep them anyway"
            )
        try:
            env = gym.make(env_id, **env_kwargs)
            _write_dataset(root, dataset_id, kept, env, manifest, records, staging)
            env.close()
        except KeyboardInterrupt as stop:  # nothing is half-written: the build folder is gone
            if not final.exists():
                return summary(None, 0, stop)
        for p in staging.iterdir():  # the dataset is in place: the staged run is done
            if p.name != _LOCK:
                _discard(p)
    return summary(final, len(kept))


def _episode_file(staging: Path, k: int) -> Path:
    return staging / f"episode_{k:06d}.npz"


def _discard(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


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


@contextmanager
def _writer_lock(staging: Path, dataset_id: str, root: Path) -> Iterator[None]:
    """Hold the writer lock of ``ROOT/ID`` (``ValueError`` naming the holder's pid if taken).

    On the way out a staging folder left holding nothing but the lock is removed, with its
    empty parents.
    """
    import fcntl

    staging.mkdir(parents=True, exist_ok=True)
    lock = staging / _LOCK
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise ValueError(
                f"dataset {dataset_id} under {root} is being written by another gcm demos "
                f"(pid {pid})"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            if [p.name for p in staging.iterdir()] == [_LOCK]:
                lock.unlink()  # still held: a writer that opened it first is refused
                _remove_empty_folders(staging, root / _STAGING)
    finally:
        os.close(fd)


def _adopt_manifest(staging: Path, dataset_id: str, manifest: dict) -> None:
    """Resume the run of ``staging`` if it is this one; start it if the folder is empty."""
    mfile = staging / _MANIFEST
    want = json.loads(json.dumps(manifest, default=str))
    if not (mfile.exists() or mfile.is_symlink()):
        others = sorted(p.name for p in staging.iterdir() if p.name != _LOCK)
        if others:
            raise ValueError(
                f"{staging} holds {others[0]} ({len(others)} entries) but no {_MANIFEST}: "
                "nothing in it can be shown to be this run's; remove the folder"
            )
        atomic_write_text(mfile, json.dumps(manifest, indent=1, default=str))
        return
    try:
        if mfile.is_symlink() or not mfile.is_file():
            raise ValueError
        old = json.loads(mfile.read_text(encoding="utf-8"))
        if not isinstance(old, dict):
            raise ValueError
    except (OSError, ValueError):
        raise ValueError(
            f"{mfile}: not a gcm demos manifest (damaged); remove {staging} to start afresh"
        ) from None
    if old == want:
        return
    diff = sorted(k for k in set(want) | set(old) if old.get(k) != want.get(k))
    if {"code_digest", "gcm_env_version"} & set(diff):
        raise ValueError(
            f"{staging} holds an interrupted run of {dataset_id!r} made by other code "
            f"(code {old.get('code_digest')}, gcm-env {old.get('gcm_env_version')}; this is "
            f"{want['code_digest']}, {want['gcm_env_version']}): it cannot be resumed; "
            "remove the folder"
        )
    raise ValueError(
        f"{staging} holds an interrupted run of {dataset_id!r} with other settings "
        f"({', '.join(diff)}); run the same command to resume it, or remove the folder"
    )


def _clear_leftovers(staging: Path) -> None:
    """Remove what a killed run of this dataset left half-made: build folders, temporary files
    (under the lock, so never a live writer's)."""
    for p in staging.iterdir():
        if p.name.startswith((".build-", ".episode_", f".{Path(_MANIFEST).stem}.")):
            _discard(p)


def _resume(staging: Path, identity: str, seed: int, episodes: int, note) -> dict:
    """The staged episodes of this run; any other staged episode file is removed, with a note."""
    done: dict[int, EpisodeRecord] = {}
    for k in range(episodes):
        f = _episode_file(staging, k)
        if not (f.exists() or f.is_symlink()):
            continue
        try:
            rec = EpisodeRecord.load(f, identity={"seed": seed + k, "run": identity})
            if rec.seed != seed + k:
                raise ValueError(f"damaged (seed {rec.seed})")
            done[k] = rec
        except ValueError as e:
            note(f"{f}: {e}; recomputing episode {k} (seed {seed + k})")
            _discard(f)
    return done


def _remove_empty_folders(path: Path, top: Path) -> None:
    """Remove ``path`` and its parents up to ``top`` (included) while they are empty."""
    for p in (path, *path.parents):
        try:
            p.rmdir()
        except OSError:
            return
        if p == top:
            return


def _write_dataset(
    root: Path, dataset_id: str, kept, env, manifest: dict, records, build_in: Path
) -> None:
    """Build the Minari dataset under a temporary root in ``build_in`` (the run's staging
    folder, on the same file system) and rename it in place: an interrupted build leaves no
    part of the dataset, and a killed one only a ``.build-*`` folder the next run removes."""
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
    build_root = Path(tempfile.mkdtemp(prefix=".build-", dir=build_in))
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
                with atomic_output(target) as tmp:
                    shutil.copyfile(ns_meta, tmp)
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
