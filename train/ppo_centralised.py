"""PPO on the centralised GCM env (stable-baselines3), in one file.

One policy commands the whole fleet from the centralised observation of
``gcm_env/Academic-v0`` (or any registered id). The script trains, saves the model, then runs
deterministic evaluation episodes and writes their statistics next to the model.

    python train/ppo_centralised.py --total-timesteps 200000 --seed 1 --out runs/ppo_academic

Needs the ``rl`` extra (``pip install -e '.[rl]'``: stable-baselines3 and torch).
Outputs under ``--out``: ``model.zip`` (the SB3 model), ``eval.json`` (mean return, success
rate, mean episode length, termination causes) and ``args.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import gcm_env  # noqa: F401  (registers the gcm_env/ ids)


@dataclass
class Args:
    env_id: str = "gcm_env/Academic-v0"
    """the Gymnasium id to train on"""
    total_timesteps: int = 200_000
    """total environment steps of training (summed over the parallel envs)"""
    seed: int = 1
    """seed of the envs (env i gets seed + i), the policy and the evaluation"""
    out: str = "runs/ppo_centralised"
    """output folder for model.zip, eval.json and args.json"""
    num_envs: int = 8
    """parallel copies of the env (a gymnasium SyncVectorEnv-like SB3 DummyVecEnv)"""
    start_noise: float = 0.1
    """standard deviation of the start-formation noise, m and rad (variety for training)"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    n_steps: int = 256
    """steps per env per rollout"""
    batch_size: int = 256
    """minibatch size"""
    n_epochs: int = 10
    """optimisation epochs per rollout"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    net_arch: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the policy and value networks"""
    eval_episodes: int = 10
    """deterministic evaluation episodes after training"""
    device: str = "cpu"
    """torch device"""


def parse_args() -> Args:
    """Command-line flags named after the fields of :class:`Args` (``--total-timesteps``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if f.name == "net_arch":
            parser.add_argument(flag, type=int, nargs="+", default=list(f.default))
        else:
            parser.add_argument(flag, type=type(f.default), default=f.default)
    ns = parser.parse_args()
    values = vars(ns)
    values["net_arch"] = tuple(values["net_arch"])
    return Args(**values)


def make_env(env_id: str, seed: int, start_noise: float):
    """A thunk making one monitored env (SB3's vec envs call it once per copy)."""

    def thunk() -> gym.Env:
        env = gym.make(env_id, start_noise=start_noise)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env.action_space.seed(seed)
        return env

    return thunk


def evaluate(model, env_id: str, episodes: int, seed: int) -> dict:
    """Deterministic episodes of ``model``: return, length, success and termination causes."""
    env = gym.make(env_id)
    returns, lengths, causes = [], [], Counter()
    for k in range(episodes):
        obs, info = env.reset(seed=seed + 10_000 + k)
        done, ret, length = False, 0.0, 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            length += 1
            done = terminated or truncated
        returns.append(ret)
        lengths.append(length)
        causes[info["termination_cause"] or "time_limit"] += 1
    env.close()
    return {
        "episodes": episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_length": float(np.mean(lengths)),
        "success_rate": causes["success"] / episodes,
        "causes": dict(causes),
    }


def main() -> None:
    args = parse_args()
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "args.json").write_text(json.dumps(dataclasses.asdict(args), indent=2))

    # 1. environments
    envs = DummyVecEnv(
        [make_env(args.env_id, args.seed + i, args.start_noise) for i in range(args.num_envs)]
    )
    envs.seed(args.seed)

    # 2. agent
    model = PPO(
        "MlpPolicy",
        envs,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        ent_coef=args.ent_coef,
        policy_kwargs={"net_arch": list(args.net_arch)},
        seed=args.seed,
        device=args.device,
        verbose=0,
    )

    # 3. train
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.total_timesteps)
    train_s = time.perf_counter() - t0
    model.save(out / "model.zip")
    envs.close()

    # 4. evaluate
    stats = evaluate(model, args.env_id, args.eval_episodes, args.seed)
    stats.update(total_timesteps=args.total_timesteps, train_seconds=round(train_s, 2))
    (out / "eval.json").write_text(json.dumps(stats, indent=2))
    print(json.dumps(stats, indent=2))


if __name__ == "__main__":
    main()
