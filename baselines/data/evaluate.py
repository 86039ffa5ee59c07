"""One evaluation protocol for every fleet policy: planner expert, controllers, learned policies.

A *policy* is any object with ``reset(env, seed)`` (called right after
``env.reset(seed=seed)``; a privileged policy may read ``env.unwrapped``) and
``act(obs) -> action``. :func:`make_policy` builds one from a name (``expert`` or a controller
of :mod:`baselines.policies.controllers`) or from the path of a policy saved by ``train/``
(:class:`SavedPolicy`).

:func:`evaluate` runs one episode per seed, each reset with that seed, and returns the rows and
the summary of the ``gcm evaluate`` contract (``shared/spec/interfaces.md``). ``compute_s`` is
the policy's own compute in the episode: ``reset`` (planning, for the expert) plus every
``act``, not the simulation. ``evaluate(..., shield=True)`` wraps the policy in
:class:`baselines.policies.shield.Shield`: rows gain ``shield_interventions`` (steps whose
action the filter replaced) and the summary ``shield_rate`` (those steps over all steps).

Seeds: :data:`EVAL_SEEDS` (held out) and :data:`VALIDATION_SEEDS` (the training scripts'
end-of-training check) lie above :data:`TRAIN_SEED_LIMIT`; every training env, demonstration
and policy seed is below it (``check_training_seeds``), so training never sees an evaluation
episode.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import gcm_env  # noqa: F401  (registers the gcm_env/ ids)
from gcm_env.stats import wilson_interval
from gcm_env.task import is_violation

__all__ = [
    "EVAL_SEEDS",
    "TRAIN_SEED_LIMIT",
    "VALIDATION_SEEDS",
    "Policy",
    "SavedPolicy",
    "check_training_seeds",
    "evaluate",
    "make_policy",
    "run_episode",
    "summarise",
    "wilson_interval",
    "wrapped",
]

#: Every seed a training script, a demonstration dataset or a training env uses is below this.
TRAIN_SEED_LIMIT = 1_000_000
#: The held-out seeds of the results, 100 per env (``--seeds 2000000-2000099``).
EVAL_SEEDS: range = range(2_000_000, 2_000_100)
#: Seeds of the evaluation at the end of each training run (never the held-out ones).
VALIDATION_SEEDS: range = range(1_500_000, 1_500_020)


class Policy(Protocol):
    """What :func:`evaluate` drives (the planner expert's shape)."""

    def reset(self, env: gym.Env, seed: int | None) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


def check_training_seeds(seeds: Iterable[int], what: str) -> None:
    """Raise ``ValueError`` if any of ``seeds`` is not a training seed (0 <= s < limit)."""
    bad = [int(s) for s in seeds if not 0 <= int(s) < TRAIN_SEED_LIMIT]
    if bad:
        raise ValueError(
            f"{what}: seed {bad[0]} is not a training seed (training uses 0 to "
            f"{TRAIN_SEED_LIMIT - 1}; evaluation seeds start at {TRAIN_SEED_LIMIT})"
        )


# ----------------------------------------------------------------------------- saved policies


class SavedPolicy:
    """A policy written by ``train/``: ``policy.pt`` (:mod:`baselines.policies.policy_nets`).

    Its ``meta`` holds ``view``: ``"central"`` (the network maps the env's flat observation
    (obs_dim,) to the flat action) or ``"per_robot"`` (parameters shared across robots: the
    network maps each robot's own observation (N, agent_obs_dim) to its action
    (N, action_dim), for any N) or ``"graph"`` (the same input, read as the communication graph
    by :class:`~baselines.policies.graph_net.GraphPolicy`), plus ``method``, ``env_id`` and
    ``command`` (how it was trained).

    Args:
        path: ``policy.pt`` or a folder holding it.
    """

    def __init__(self, path: str | Path) -> None:
        from baselines.policies.numpy_nets import numpy_forward
        from baselines.policies.policy_nets import load_policy_file

        p = Path(path)
        if p.is_dir():
            p = p / "policy.pt"
        if not p.is_file():
            raise ValueError(f"{path}: no saved policy (expected a policy.pt written by train/)")
        self.net, self.meta = load_policy_file(p)
        self.view = self.meta.get("view")
        if self.view not in ("central", "per_robot", "graph"):
            raise ValueError(
                f"{p}: meta view must be central, per_robot or graph, got {self.view!r}"
            )
        self.path = p
        self.name = self.meta.get("method", p.parent.name)
        # acting runs in numpy: the same arithmetic without torch's per-operator dispatch, which
        # is most of the time of one fleet's step (baselines/policies/numpy_nets.py)
        self._forward = numpy_forward(self.net)

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        from baselines.policies.policy_nets import NEIGHBOUR_SLOT

        self._sim = sim = env.unwrapped.sim
        task = sim.task
        config = self.meta["config"]
        if self.view == "central":
            want, got = config.get("obs_dim"), task.obs_dim
        elif "own_dim" in config:  # a per-robot or graph net: its own features, then slots
            want = config["own_dim"]
            got = task.agent_obs_dim - NEIGHBOUR_SLOT * (task.n_robots - 1)
        else:  # one MLP over a robot's whole observation (train/marl.py's export)
            want, got = config.get("obs_dim"), task.agent_obs_dim
        if want is not None and want != got:
            trained = self.meta.get("env_kwargs")
            hint = f"; it was trained with env kwargs {trained}" if trained else ""
            raise ValueError(
                f"{self.path}: the network reads {want} observation features but this env gives "
                f"{got} ({task.n_rays} rays per robot, world_config rays={sim.world_config.rays!r})"
                f"{hint}"
            )
        self._check_observation_options(task.config)

    def _check_observation_options(self, config: Any) -> None:
        """Refuse an env whose observation options differ from those the network was trained
        with (a near_goal_range of 0.5 instead of 1 gives the same length, other values)."""
        from gcm_env.task import observation_options

        trained = dict((self.meta.get("env_kwargs") or {}).get("task_config") or {})
        if self.view == "central" or not trained:
            return
        have = observation_options(config)
        for key, want in observation_options(trained).items():
            if want != have[key]:
                raise ValueError(
                    f"{self.path}: trained with task_config {key}={want!r}, this env has "
                    f"{have[key]!r}"
                )

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.view != "central":  # per_robot and graph read every robot's own observation
            sim = self._sim
            obs = sim.task.observe_agents(sim.state, sim.track.connected)
        x = np.asarray(obs, dtype=np.float32)
        a = self._forward(x[None])[0] if self.view == "central" else self._forward(x)
        return a.reshape(-1)


def wrapped(
    policy: Policy,
    shield: bool | str | Mapping[str, str] | None,
    dither: float | Mapping[str, float] | None = None,
) -> Policy:
    """``policy`` with stalled robots' pushes (``dither``: their standard deviation, or the
    keyword arguments of :class:`~baselines.policies.dither.StallDither`; None or 0: none), then
    behind the shield (``shield``: see :func:`baselines.policies.shield.shielded`)."""
    from baselines.policies.dither import StallDither
    from baselines.policies.shield import shielded

    if isinstance(dither, Mapping):
        policy = StallDither(policy, **dither)
    elif dither:
        policy = StallDither(policy, sigma=float(dither))
    return shielded(policy, shield)


def make_policy(spec: str | Policy) -> Policy:
    """A policy from a name (``expert`` or one of
    :data:`baselines.policies.controllers.CONTROLLERS`) or a saved policy path."""
    if not isinstance(spec, str):
        return spec
    from baselines.policies.controllers import CONTROLLERS

    if spec in CONTROLLERS:
        return CONTROLLERS[spec]()
    if spec == "expert":
        try:
            from baselines.policies.expert import ExpertPolicy
        except ImportError as e:
            raise ValueError(f"policy 'expert': the planner expert is not available ({e})") from e
        return ExpertPolicy()
    if Path(spec).exists():
        return SavedPolicy(spec)
    known = ", ".join(["expert", *CONTROLLERS])
    raise ValueError(f"policy {spec!r}: not one of {known} and no such file or folder")


# ----------------------------------------------------------------------------- the protocol


def run_episode(env: gym.Env, policy: Policy, seed: int) -> dict[str, Any]:
    """One episode of ``policy`` from ``env.reset(seed=seed)``: the row of the contract.

    Row keys: ``seed``, ``success``, ``cause`` (``""``: time limit), ``steps``, ``return``,
    ``min_lambda2`` and ``mean_lambda2`` (over the reset state and every step),
    ``low_lambda2_steps`` (steps with ``lambda2 < lambda2_min``), ``compute_s`` (policy
    compute, s), ``time_to_goal_s`` (simulated s, None without success); with a
    :class:`~baselines.policies.shield.Shield`, ``shield_interventions``.
    """
    from baselines.policies.shield import Shield

    obs, info = env.reset(seed=int(seed))
    sim = env.unwrapped.sim
    lambda2_min = float(sim.scenario.gcm.lambda2_min)
    dt = float(sim.dynamics.dt)
    t0 = time.perf_counter()
    policy.reset(env, int(seed))
    compute = time.perf_counter() - t0
    lambdas = [float(info["lambda2"])]
    ret, steps, done = 0.0, 0, False
    while not done:
        t0 = time.perf_counter()
        action = policy.act(obs)
        compute += time.perf_counter() - t0
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        steps += 1
        lambdas.append(float(info["lambda2"]))
        done = terminated or truncated
    lam = np.asarray(lambdas)
    success = bool(info.get("is_success", False))
    row = {
        "seed": int(seed),
        "success": success,
        "cause": str(info.get("termination_cause", "")),
        "steps": steps,
        "return": ret,
        "min_lambda2": float(lam.min()),
        "mean_lambda2": float(lam.mean()),
        "low_lambda2_steps": int((lam[1:] < lambda2_min).sum()),
        "compute_s": compute,
        "time_to_goal_s": steps * dt if success else None,
    }
    if isinstance(policy, Shield):
        row["shield_interventions"] = int(policy.interventions)
        row["shield_fallbacks"] = int(policy.fallbacks)
    dither = _dither_of(policy)
    if dither is not None:
        row["dither_steps"] = int(dither.dither_steps)
    return row


def _dither_of(policy: Policy) -> Any:
    """The :class:`~baselines.policies.dither.StallDither` in ``policy`` (itself or the policy
    behind its shield), or None."""
    from baselines.policies.dither import StallDither

    for p in (policy, getattr(policy, "policy", None)):
        if isinstance(p, StallDither):
            return p
    return None


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The summary of the contract from episode rows (plus the 95 % interval and the causes)."""
    n = len(rows)
    if n == 0:
        raise ValueError("no episodes to summarise")
    wins = sum(bool(r["success"]) for r in rows)
    causes = Counter(r["cause"] or "time_limit" for r in rows)
    violations = Counter(r["cause"] for r in rows if is_violation(r["cause"]))
    goal_times = [r["time_to_goal_s"] for r in rows if r["time_to_goal_s"] is not None]
    lo, hi = wilson_interval(wins, n)
    summary = {
        "episodes": n,
        "success_rate": wins / n,
        "success_ci95": [lo, hi],
        "violation_rate": sum(violations.values()) / n,
        "violations_by_cause": dict(sorted(violations.items())),
        "causes": dict(sorted(causes.items())),
        "mean_lambda2": float(np.mean([r["mean_lambda2"] for r in rows])),
        "min_lambda2": float(np.min([r["min_lambda2"] for r in rows])),
        "mean_low_lambda2_steps": float(np.mean([r["low_lambda2_steps"] for r in rows])),
        "mean_steps": float(np.mean([r["steps"] for r in rows])),
        "mean_time_to_goal_s": float(np.mean(goal_times)) if goal_times else None,
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "compute_s_per_episode": float(np.mean([r["compute_s"] for r in rows])),
        # the median leaves out the one-off compilation of the first episode (numba, torch)
        "compute_s_median": float(np.median([r["compute_s"] for r in rows])),
    }
    if all("shield_interventions" in r for r in rows):
        steps = sum(int(r["steps"]) for r in rows)
        replaced = sum(int(r["shield_interventions"]) for r in rows)
        summary["shield_rate"] = replaced / steps if steps else 0.0
    if all("shield_fallbacks" in r for r in rows):
        steps = sum(int(r["steps"]) for r in rows)
        withdrawn = sum(int(r["shield_fallbacks"]) for r in rows)
        summary["fallback_rate"] = withdrawn / steps if steps else 0.0
    if all("dither_steps" in r for r in rows):
        steps = sum(int(r["steps"]) for r in rows)
        pushed = sum(int(r["dither_steps"]) for r in rows)
        summary["dither_rate"] = pushed / steps if steps else 0.0
    return summary


def _policy_name(spec: str | Policy, policy: Policy) -> str:
    """The name of the result: the spec as given, ``+ dither(sigma)`` when dithered, ``+
    shield`` when shielded."""
    from baselines.policies.shield import Shield

    if isinstance(spec, str):
        dither = _dither_of(policy)
        return (
            spec
            + (f" + {dither.label}" if dither is not None else "")
            + (policy.suffix if isinstance(policy, Shield) else "")
        )
    return getattr(policy, "name", type(policy).__name__)


def evaluate(
    policy: str | Policy,
    env_id: str,
    seeds: Iterable[int],
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    shield: bool | str | Mapping[str, str] = False,
    dither: float | Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """Run ``policy`` for one episode per seed on ``gymnasium.make(env_id, **env_kwargs)``
    (behind the :class:`~baselines.policies.shield.Shield` when ``shield``: ``True`` or
    ``"hold"``, or ``"brake"`` for its braking check, or a mapping of its settings such as
    ``{"mode": "brake", "choice": "command"}``; with ``dither`` (a standard deviation, or
    the keyword arguments of :class:`~baselines.policies.dither.StallDither`), stalled robots
    get random pushes, which the shield then checks).

    Returns:
        ``{"policy", "env_id", "env_kwargs", "episodes": [row, ...], "summary": {...}}`` with
        the rows of :func:`run_episode` and the summary of :func:`summarise`.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("no seeds to evaluate")
    pol = wrapped(make_policy(policy), shield, dither)
    try:
        env = gym.make(env_id, **dict(env_kwargs or {}))
    except (gym.error.Error, TypeError) as e:
        raise ValueError(f"env {env_id!r} with {dict(env_kwargs or {})}: {e}") from None
    rows = []
    try:
        for s in seeds:
            rows.append(run_episode(env, pol, s))
            if on_episode is not None:
                on_episode(rows[-1])
    finally:
        env.close()
    return {
        "policy": _policy_name(policy, pol),
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs or {}),
        "episodes": rows,
        "summary": summarise(rows),
    }
