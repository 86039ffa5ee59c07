"""Discounted returns of policies on the same episodes: which behaviour a learner's discount
prefers (docs/rl.md, "the discount").

The v1 reward guarantees that every success returns more than every failure on undiscounted
returns only. This prints, per seed and policy, the episode's length, outcome and
``sum_t gamma^t r_t`` for each ``--gammas`` value, e.g. the planner expert's connected Academic
episodes against a learned fleet's fast ``goal_without_connectivity``::

    PYTHONPATH=. python benchmarks/discounted_returns.py --policies expert,models/OLD_MAPPO \\
        --env gcm_env/Academic-v1 --seeds 2000000-2000002
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import gcm_env  # noqa: F401  (registers the ids)
from baselines.cli.seeds import parse_seeds
from baselines.data.evaluate import make_policy


def discounted(rewards: np.ndarray, gammas: list[float]) -> dict[float, float]:
    """``sum_t gamma^t r_t`` of one episode's rewards for each gamma."""
    t = np.arange(len(rewards))
    return {g: float((rewards * g**t).sum()) for g in gammas}


def rollout(env_id: str, spec: str, seed: int, env_kwargs: dict) -> tuple[np.ndarray, str]:
    """The rewards and the end (``termination_cause``, ``""``: time limit) of one episode."""
    env = gym.make(env_id, **env_kwargs)
    try:
        policy = make_policy(spec)
        obs, _ = env.reset(seed=seed)
        policy.reset(env, seed)
        rewards = []
        while True:
            obs, r, terminated, truncated, info = env.step(policy.act(obs))
            rewards.append(r)
            if terminated or truncated:
                return np.asarray(rewards), str(info.get("termination_cause", "")) or "time_limit"
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policies", required=True, help="comma-separated gcm evaluate POLICY specs")
    p.add_argument("--env", default="gcm_env/Academic-v1")
    p.add_argument("--seeds", type=parse_seeds, default=parse_seeds("2000000-2000002"))
    p.add_argument("--start-noise", type=float, default=0.1)
    p.add_argument("--gammas", default="0.99,0.995,0.999,1.0")
    a = p.parse_args(argv)
    gammas = [float(g) for g in a.gammas.split(",")]
    print("seed | policy | steps | end | " + " | ".join(f"gamma {g}" for g in gammas))
    for seed in a.seeds:
        for spec in a.policies.split(","):
            rewards, end = rollout(a.env, spec, seed, {"start_noise": a.start_noise})
            values = " | ".join(f"{v:.2f}" for v in discounted(rewards, gammas).values())
            print(f"{seed} | {spec} | {len(rewards)} | {end} | {values}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
