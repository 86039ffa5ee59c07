"""PPO started from a behaviour-cloned policy, kept near the demonstrations early on.

The PPO of ``train/ppo.py`` (same flags, same outputs), with three changes:

1. the actor starts from a central BC policy (``--bc-policy``, written by
   ``train/bc.py --view central`` with the same ``--hidden``);
2. for the first ``--critic-warmup`` env steps only the critic learns (the actor is frozen),
   so that the random critic's first advantages do not undo the clone;
3. after every PPO update, ``--bc-steps`` minibatches of the demonstrations (``--bc-dataset``)
   take a gradient step on ``bc_coef(t) * -log pi(a_expert | s)``, with ``bc_coef`` falling
   linearly from ``--bc-coef`` to 0 at ``--bc-decay-fraction`` of the budget: the
   demonstration-augmented policy gradient of Rajeswaran et al. (DAPG, RSS 2018), applied as
   interleaved steps on PPO's optimiser rather than a term inside PPO's loss.

    python train/bc.py --dataset data/gcm/academic-v1 --view central --out runs/bc
    python train/bc_ppo.py --bc-policy runs/bc --bc-dataset data/gcm/academic-v1 --out runs/bc_ppo
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from baselines.policies import policy_nets as nets  # noqa: E402
from train import ppo  # noqa: E402
from train.bc import load_dataset  # noqa: E402
from train.common import parse_args, run_seeds  # noqa: E402


@dataclass
class Args(ppo.Args):
    out: str = "runs/bc_ppo"
    """output folder"""
    bc_policy: str = "runs/bc"
    """central BC policy (folder or policy.pt of train/bc.py) the actor starts from"""
    bc_dataset: str = ""
    """demonstrations of the BC term (a gcm demos folder); empty: no BC term"""
    bc_coef: float = 1.0
    """initial weight of the BC term"""
    bc_decay_fraction: float = 0.3
    """fraction of the budget at which the BC weight reaches 0"""
    bc_steps: int = 10
    """BC minibatch steps after each PPO update"""
    bc_batch_size: int = 256
    """demonstration transitions per BC step"""
    critic_warmup: int = 20_000
    """env steps during which the actor is frozen and only the critic learns"""
    log_std_init: float = -1.5
    """initial log standard deviation (small: explore near the clone)"""


def _actor_params(policy: Any) -> list:
    return [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
    ]


def setup(model: Any, args: Args) -> list:
    """Load the BC actor into ``model`` and return the warm-up and BC-term callbacks."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    path = Path(args.bc_policy)
    net, meta = nets.load_policy_file(path / "policy.pt" if path.is_dir() else path)
    if meta.get("view") != "central" or list(net.config["hidden"]) != list(args.hidden):
        raise ValueError(
            f"--bc-policy {args.bc_policy}: need a central BC policy with hidden "
            f"{list(args.hidden)}, got view {meta.get('view')} hidden {net.config.get('hidden')}"
        )
    if net.config["obs_dim"] != model.observation_space.shape[0]:
        raise ValueError(f"--bc-policy {args.bc_policy}: observation size differs from the env")
    net.to_sb3(model.policy)
    demos = load_dataset(args.bc_dataset, "central") if args.bc_dataset else None
    rng = np.random.default_rng(args.seed)

    class DemoRegulariser(BaseCallback):
        def _on_rollout_start(self) -> None:
            t = self.num_timesteps
            frozen = t < args.critic_warmup
            for p in _actor_params(self.model.policy):
                p.requires_grad_(not frozen)
            self.logger.record("train/actor_frozen", float(frozen))
            horizon = max(1.0, args.bc_decay_fraction * args.total_timesteps)
            coef = args.bc_coef * max(0.0, 1.0 - t / horizon)
            self.logger.record("train/bc_coef", coef)
            if demos is None or coef == 0.0 or frozen or t == 0:
                return
            policy = self.model.policy
            total = 0.0
            for _ in range(args.bc_steps):
                idx = rng.integers(0, len(demos["obs"]), args.bc_batch_size)
                obs = torch.as_tensor(demos["obs"][idx])
                act = torch.as_tensor(demos["act"][idx])
                _, log_prob, _ = policy.evaluate_actions(obs, act)
                loss = -coef * log_prob.mean()
                policy.optimizer.zero_grad()
                loss.backward()
                policy.optimizer.step()
                total += loss.item()
            self.logger.record("train/bc_loss", total / args.bc_steps)

        def _on_step(self) -> bool:
            return True

    return [DemoRegulariser()]


def train_one(args: Args) -> dict:
    """One BC+PPO run (``train/ppo.py``'s loop with :func:`setup`)."""
    return ppo.train_one(args, setup=setup)


def main(argv: list[str] | None = None) -> None:
    args, runner = parse_args(Args, __doc__.split("\n\n")[0], argv)
    for summary in run_seeds(train_one, args, runner):
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
