"""PPO-Lagrangian on the native vector env, in one file (CleanRL's style).

The constraint is Safety-Gymnasium's: ``info["cost"]`` (v1 ids: 1.0 on a step whose
``lambda2 < lambda2_min``, else 0) summed over an episode must stay within ``--cost-limit``.
A second critic learns the cost's value; the policy ascends ``(A_r - lam A_c) / (1 + lam)`` and
the multiplier ``lam >= 0`` follows ``lam += lagrangian_lr * (mean episode cost - cost_limit)``
after each rollout. ``--lagrangian false`` is plain PPO on the same code (the comparison row).

    python train/ppo_lagrangian.py --env-id gcm_env/WallGap-v1 --total-timesteps 2000000 \\
        --cost-limit 5 --out runs/ppo_lag_wallgap
    python train/ppo_lagrangian.py --lagrangian false --out runs/ppo_wallgap   # the baseline
    gcm evaluate runs/ppo_lag_wallgap --env gcm_env/WallGap-v1 --seeds 2000000-2000049

One centralised Gaussian policy (tanh MLP, state-independent log-std) commands the fleet from
the flat observation. Outputs under ``--out``: ``policy.pt`` (the deterministic actor, a
:class:`~baselines.policies.policy_nets.CentralMLP`, for ``gcm evaluate``), ``curve.json``
(per rollout: env steps, episodes ended, success rate, return, cost, ``lam``), ``args.json``.

Maintained libraries tried first (``pip install --dry-run -c constraints.txt``, docs/rl.md):
``omnisafe`` needs ``safety-gymnasium``, whose 1.0.0 pins ``gymnasium==0.28.1`` (and a pygame
that does not build here); ``fsrl`` is not on the index. Neither installs beside gymnasium 1.4,
hence this file.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

import gcm_env  # noqa: E402,F401 - registers the ids
from baselines.policies.policy_nets import CentralMLP, save_policy_file  # noqa: E402
from train.common import command_line, json_object, parse_args, write_json  # noqa: E402


@dataclass(frozen=True)
class Args:
    env_id: str = "gcm_env/WallGap-v1"
    """registered id with a native vector env"""
    seed: int = 0
    """seed of torch and of the env's resets"""
    total_timesteps: int = 1_000_000
    """env steps over all fleets"""
    num_envs: int = 32
    """fleets stepped together"""
    num_steps: int = 256
    """steps per fleet per rollout"""
    lagrangian: bool = True
    """constrain the episode cost (False: plain PPO)"""
    cost_limit: float = 5.0
    """budget of info["cost"] per episode (steps below lambda2_min)"""
    lagrangian_lr: float = 0.05
    """step of the multiplier per rollout"""
    lam_init: float = 0.0
    """initial multiplier"""
    learning_rate: float = 3e-4
    """Adam step of the policy and both critics"""
    gamma: float = 0.99
    """discount"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    num_minibatches: int = 8
    """minibatches per epoch"""
    update_epochs: int = 4
    """epochs per rollout"""
    clip_coef: float = 0.2
    """PPO clip"""
    ent_coef: float = 0.0
    """entropy bonus"""
    vf_coef: float = 0.5
    """weight of the two value losses"""
    max_grad_norm: float = 0.5
    """gradient clip"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layers of the actor and the critics"""
    env_kwargs: str = ""
    """JSON object of gymnasium.make_vec kwargs, e.g. '{"curriculum": {"difficulty": 0}}'"""
    curriculum_fraction: float = 0.5
    """with a start curriculum: its difficulty rises from 0 to 1 over this share of the steps"""
    out: str = "runs/ppo_lagrangian"
    """output folder"""


def mlp(sizes: list[int], out: int, std: float = np.sqrt(2)) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        lin = nn.Linear(a, b)
        nn.init.orthogonal_(lin.weight, std)
        nn.init.zeros_(lin.bias)
        layers += [lin, nn.Tanh()]
    return nn.Sequential(*layers, nn.Linear(sizes[-1], out))


class Agent(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        sizes = [obs_dim, *hidden]
        self.actor = mlp(sizes, act_dim)
        nn.init.orthogonal_(self.actor[-1].weight, 0.01)
        self.reward_critic = mlp(sizes, 1)
        self.cost_critic = mlp(sizes, 1)
        self.log_std = nn.Parameter(torch.full((act_dim,), -0.5))

    def values(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.reward_critic(x).squeeze(-1), self.cost_critic(x).squeeze(-1)

    def dist(self, x: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(self.actor(x), self.log_std.exp())

    def export(self, hidden: tuple[int, ...]) -> CentralMLP:
        """The deterministic actor (the Gaussian mean, clipped to [-1, 1] as the env does)."""
        net = CentralMLP(self.actor[0].in_features, self.actor[-1].out_features, hidden)
        body = [m for m in self.actor if isinstance(m, nn.Linear)]
        dsts = [m for m in net.body if isinstance(m, nn.Linear)]
        for dst, src in zip(dsts, body[:-1], strict=True):
            dst.load_state_dict(src.state_dict())
        net.head.load_state_dict(body[-1].state_dict())
        return net.eval()


def gae(rewards, values, next_value, dones, gamma, lam):
    """Generalised advantage estimates and returns, (T, B) tensors; ``dones[t]``: the episode
    ended at step t (same-step autoreset, so step t + 1 starts a new one)."""
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(rewards.shape[0])):
        nxt = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        live = 1.0 - dones[t]
        delta = rewards[t] + gamma * nxt * live - values[t]
        last = delta + gamma * lam * live * last
        adv[t] = last
    return adv, adv + values


def train(args: Args) -> dict:
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    envs = gym.make_vec(
        args.env_id,
        num_envs=args.num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode="same_step",
        **json_object(args.env_kwargs, "--env-kwargs"),
    )
    curriculum = getattr(envs, "curriculum", None) is not None
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim, args.hidden)
    opt = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    t_, b_ = args.num_steps, args.num_envs
    buf = {k: torch.zeros((t_, b_)) for k in ("logp", "rew", "cost", "done", "vr", "vc")}
    obs_buf = torch.zeros((t_, b_, obs_dim))
    act_buf = torch.zeros((t_, b_, act_dim))
    obs, _ = envs.reset(seed=args.seed)
    obs = torch.as_tensor(obs)
    ep_ret, ep_cost = np.zeros(b_), np.zeros(b_)
    lam, steps, curve, t0 = float(args.lam_init), 0, [], time.time()
    out = Path(args.out)
    write_json(out / "args.json", {"args": dataclasses.asdict(args), "command": command_line()})
    while steps < args.total_timesteps:
        if curriculum:  # as train/marl.py: starts move back along the path as training goes
            span = max(1.0, args.curriculum_fraction * args.total_timesteps)
            envs.set_curriculum_difficulty(min(1.0, steps / span))
        ended = {"ret": [], "cost": [], "success": []}
        for t in range(t_):
            with torch.no_grad():
                d = agent.dist(obs)
                a = d.sample()
                vr, vc = agent.values(obs)
            obs_buf[t], act_buf[t] = obs, a
            buf["logp"][t], buf["vr"][t], buf["vc"][t] = d.log_prob(a).sum(-1), vr, vc
            nxt, r, term, trunc, info = envs.step(a.clamp(-1, 1).numpy())
            cost = np.asarray(info["cost"], dtype=np.float64)
            done = term | trunc
            buf["rew"][t] = torch.as_tensor(r, dtype=torch.float32)
            buf["cost"][t] = torch.as_tensor(cost, dtype=torch.float32)
            buf["done"][t] = torch.as_tensor(done, dtype=torch.float32)
            ep_ret += r
            ep_cost += cost
            for i in np.flatnonzero(done):
                ended["ret"].append(ep_ret[i])
                ended["cost"].append(ep_cost[i])
                ended["success"].append(float(info["is_success"][i]))
                ep_ret[i] = ep_cost[i] = 0.0
            obs = torch.as_tensor(nxt)
        steps += t_ * b_
        with torch.no_grad():
            nvr, nvc = agent.values(obs)
        adv_r, ret_r = gae(buf["rew"], buf["vr"], nvr, buf["done"], args.gamma, args.gae_lambda)
        adv_c, ret_c = gae(buf["cost"], buf["vc"], nvc, buf["done"], args.gamma, args.gae_lambda)
        if args.lagrangian and ended["cost"]:
            step = args.lagrangian_lr * (float(np.mean(ended["cost"])) - args.cost_limit)
            lam = max(0.0, lam + step)
        flat = {
            "obs": obs_buf.reshape(-1, obs_dim),
            "act": act_buf.reshape(-1, act_dim),
            "logp": buf["logp"].reshape(-1),
            "adv_r": adv_r.reshape(-1),
            "adv_c": adv_c.reshape(-1),
            "ret_r": ret_r.reshape(-1),
            "ret_c": ret_c.reshape(-1),
        }
        n = flat["obs"].shape[0]
        mb = n // args.num_minibatches
        for _ in range(args.update_epochs):
            perm = torch.randperm(n)
            for start in range(0, n, mb):
                idx = perm[start : start + mb]
                d = agent.dist(flat["obs"][idx])
                ratio = (d.log_prob(flat["act"][idx]).sum(-1) - flat["logp"][idx]).exp()
                ar = flat["adv_r"][idx]
                ac = flat["adv_c"][idx]
                ar = (ar - ar.mean()) / (ar.std() + 1e-8)
                ac = ac - ac.mean()  # centred only: its scale is what lam weighs
                adv = (ar - lam * ac) / (1.0 + lam) if args.lagrangian else ar
                pg = torch.max(
                    -adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)
                ).mean()
                vr, vc = agent.values(flat["obs"][idx])
                v_loss = ((vr - flat["ret_r"][idx]) ** 2).mean()
                v_loss = v_loss + ((vc - flat["ret_c"][idx]) ** 2).mean()
                loss = pg - args.ent_coef * d.entropy().sum(-1).mean() + args.vf_coef * v_loss
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                opt.step()
        point = {
            "env_steps": steps,
            "episodes": len(ended["ret"]),
            "success_rate": float(np.mean(ended["success"])) if ended["success"] else None,
            "return": float(np.mean(ended["ret"])) if ended["ret"] else None,
            "cost": float(np.mean(ended["cost"])) if ended["cost"] else None,
            "lam": lam,
            "wall_s": round(time.time() - t0, 1),
        }
        curve.append(point)
        print(point, flush=True)
    envs.close()
    meta = {"view": "central", "method": "ppo-lagrangian" if args.lagrangian else "ppo"}
    save_policy_file(
        out / "policy.pt", agent.export(args.hidden), {**meta, "command": command_line()}
    )
    write_json(out / "curve.json", curve)  # as train/ppo.py's: a list of points
    return {"env_steps": steps, "final": curve[-1], "policy": str(out / "policy.pt")}


if __name__ == "__main__":
    args, runner = parse_args(Args, __doc__.splitlines()[0])
    from train.common import run_seeds

    print(run_seeds(train, args, runner))
