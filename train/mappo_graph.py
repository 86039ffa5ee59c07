"""MAPPO fine-tuning of the graph policy on generated forests, in one file (CleanRL's style).

The RL step of issue 15 (and issue 19's "MAPPO started from the graph policy"): the actor is a
:class:`~baselines.policies.graph_net.GraphPolicy` from ``--init`` (a ``policy.pt`` of
``train/bc.py --view graph``), shared by every robot and run on each robot's own observation
(``Task.observe_agents``: what it senses and what its neighbours pass it), Gaussian around the
network's unclipped output with a state-independent log-std. The critic is centralised, as in
MAPPO (Yu et al., NeurIPS 2022 Datasets and Benchmarks): a second graph network over the whole
fleet whose per-robot outputs are averaged into the value of the team reward, so one set of
weights values any fleet size. Each robot's PPO ratio is clipped on its own with the team
advantage (MAPPO's shared-reward form).

    python train/mappo_graph.py --init models/graph_bc_randomforest_detour \\
        --fleet-sizes 3,4,6,8 --densities 0.04,0.06,0.08 --total-timesteps 500000 \\
        --out runs/mappo_graph
    gcm evaluate runs/mappo_graph --env gcm_env/RandomForest-v1 --env-kwarg start_noise=0.1 \\
        --env-kwarg "world_config={rays: ring}" --env-kwarg "generator_kwargs={n_robots: 6}"

Generated maps need one ``GCMEnv`` per fleet (every fleet has its own forest, which the batched
native vector env cannot hold), so the fleets are stepped in turn. Each rollout takes the next
fleet size of ``--fleet-sizes``: its ``--num-envs`` fleets (densities of ``--densities`` in turn)
step ``--num-steps`` times; fleets of the other sizes wait mid-episode for their next turn.
The first ``--critic-warmup`` rollouts fit only the critic, so the clone is not pushed around
by an untrained value; after them, ``--anchor-coef`` keeps the actor's mean near the clone's
action on the rollout's states (a behaviour-cloning term, as DAPG and BC-regularised PPO do)
and ``--target-kl`` ends a rollout's epochs early (CleanRL): without both, the first
fine-tune (``--anchor-coef 0 --target-kl 0 --log-std-init -1.5 --learning-rate 1e-4``) took
the clone from 53 % validation success to 16 % at 41 k steps and 0 % at 82 k. Every
``--eval-every`` rollouts the deterministic actor runs ``--eval-episodes`` validation maps per
size (``gcm evaluate``'s protocol); the best mean
success so far (on a tie, the shorter successful episodes) is kept as ``policy.pt`` (the
initial policy included: a fine-tune that only loses keeps its start, and ``curve.json`` says
so); ``last.pt`` is the last evaluated actor.

Outputs under ``--out``: ``policy.pt`` (a ``GraphPolicy``, view ``graph``, for ``gcm evaluate``
on any fleet size), ``curve.json`` (per rollout: env steps, episodes ended, their success and
return, the mean length of the successful ones; per evaluation: success per size and the
successful episodes' mean length), ``args.json``.
"""

from __future__ import annotations

import copy
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import yaml
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

import gcm_env  # noqa: E402,F401 - registers the ids
from baselines.data.evaluate import VALIDATION_SEEDS, evaluate  # noqa: E402
from baselines.policies.graph_net import GraphPolicy  # noqa: E402
from baselines.policies.policy_nets import load_policy_file, save_policy_file  # noqa: E402
from train.bc import episode_settings  # noqa: E402
from train.common import command_line, parse_args, training_seed, write_json  # noqa: E402
from train.ppo_lagrangian import gae  # noqa: E402


@dataclass(frozen=True)
class Args:
    init: str = "models/graph_bc_randomforest_detour"
    """policy.pt (or its folder) of a graph policy: the actor's start"""
    env_id: str = "gcm_env/RandomForest-v1"
    """registered id (a generated map per episode, or a fixed scenario)"""
    env_kwargs: str = "{start_noise: 0.1, world_config: {rays: ring}}"
    """YAML mapping of gymnasium.make arguments (the policy's training kwargs)"""
    fleet_sizes: str = "3,4,6,8"
    """comma-separated fleet sizes, one per rollout in turn ('': the env's own)"""
    densities: str = "0.04,0.06,0.08"
    """comma-separated forest densities, over each size's fleets in turn ('': the default)"""
    seed: int = 0
    """seed of torch and of the env resets"""
    total_timesteps: int = 500_000
    """fleet steps over all fleets"""
    num_envs: int = 8
    """fleets of one size stepped in a rollout"""
    num_steps: int = 128
    """steps per fleet per rollout"""
    max_episode_steps: int = 600
    """time limit of a training episode (the evaluations use the env's own)"""
    critic_warmup: int = 24
    """first rollouts that fit only the critic"""
    log_std_init: float = -4.0
    """initial log-std of the Gaussian around the clone's action (the clones are brittle: the
    Academic graph clone keeps 6 of 6 episodes at a noise of std 0.02 and loses all 6 at 0.08)"""
    learning_rate: float = 3e-5
    """Adam step of the actor"""
    critic_learning_rate: float = 1e-3
    """Adam step of the critic"""
    gamma: float = 0.99
    """discount"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    num_minibatches: int = 4
    """minibatches per epoch"""
    update_epochs: int = 4
    """epochs per rollout"""
    clip_coef: float = 0.2
    """PPO clip"""
    ent_coef: float = 0.0
    """entropy bonus"""
    anchor_coef: float = 1.0
    """weight of the squared distance between the actor's mean and the initial policy's action
    on the rollout's states (keeps the fine-tune near the clone; 0: plain MAPPO)"""
    target_kl: float = 0.02
    """stop a rollout's epochs once the approximate KL to the rollout's policy exceeds this
    (CleanRL's target_kl; 0: never)"""
    max_grad_norm: float = 0.5
    """gradient clip"""
    critic_hidden: int = 128
    """width of the critic's graph network"""
    eval_every: int = 16
    """rollouts between validation evaluations (0: only at the end)"""
    eval_episodes: int = 8
    """validation maps per fleet size and evaluation"""
    threads: int = 1
    """torch CPU threads"""
    out: str = "runs/mappo_graph"
    """output folder"""


class Agent(nn.Module):
    """The shared Gaussian actor (the graph policy) and the centralised graph critic."""

    def __init__(self, actor: GraphPolicy, critic_hidden: int, log_std_init: float) -> None:
        super().__init__()
        cfg = actor.config
        self.actor = actor
        self.critic = GraphPolicy(cfg["own_dim"], 1, (critic_hidden,), cfg["rounds"])
        self.log_std = nn.Parameter(torch.full((cfg["act_dim"],), float(log_std_init)))

    def dist(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """Per-robot action distributions for (B, N, D) observations."""
        return torch.distributions.Normal(self.actor.raw(obs), self.log_std.exp())

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """(B,) value of the team reward: the mean of the critic's per-robot outputs."""
        return self.critic.raw(obs).mean(dim=(-2, -1))


class Fleets:
    """``num_envs`` GCMEnvs of one fleet size, each reset with the run's next training seed."""

    def __init__(self, args: Args, kwargs: list[dict], counter: list[int]) -> None:
        self.args, self.counter = args, counter
        self.envs = [
            gym.make(
                args.env_id,
                max_episode_steps=args.max_episode_steps,
                disable_env_checker=True,
                **kwargs[i % len(kwargs)],
            )
            for i in range(args.num_envs)
        ]
        self.ret = np.zeros(len(self.envs))
        self.length = np.zeros(len(self.envs), dtype=int)
        for env in self.envs:
            self._reset(env)

    def _reset(self, env: gym.Env) -> None:
        env.reset(seed=training_seed(self.args.seed, self.counter[0]))
        self.counter[0] += 1

    def observe(self) -> torch.Tensor:
        """(B, N, D) per-robot observations of the current states."""
        sims = [e.unwrapped.sim for e in self.envs]
        rows = [sim.task.observe_agents(sim.state, sim.track.connected) for sim in sims]
        return torch.as_tensor(np.stack(rows))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        """Step every fleet with (B, N, A) actions; an ended episode is reset at once (its
        result in the returned list). Returns rewards (B,), dones (B,), ended episodes."""
        rewards, dones, ended = np.zeros(len(self.envs)), np.zeros(len(self.envs)), []
        for i, env in enumerate(self.envs):
            _, r, term, trunc, info = env.step(actions[i].reshape(-1))
            rewards[i] = r
            self.ret[i] += r
            self.length[i] += 1
            if term or trunc:
                dones[i] = 1.0
                success = bool(info["is_success"])
                ended.append({"success": success, "return": self.ret[i], "steps": self.length[i]})
                self.ret[i], self.length[i] = 0.0, 0
                self._reset(env)
        return rewards, dones, ended

    def close(self) -> None:
        for env in self.envs:
            env.close()


def validate(path: Path, args: Args, settings: list[dict]) -> dict[str, float]:
    """Success of the saved policy on ``--eval-episodes`` validation maps per fleet size, their
    mean, and ``steps``: the mean length of the successful episodes (None without one)."""
    seeds = VALIDATION_SEEDS[: args.eval_episodes]
    by_size: dict[str, float] = {}
    lengths: list[int] = []
    for n, kwargs in _first_per_size(settings).items():
        doc = evaluate(str(path), args.env_id, seeds, kwargs)
        by_size[str(n)] = float(doc["summary"]["success_rate"])
        lengths += [row["steps"] for row in doc["episodes"] if row["success"]]
    by_size["mean"] = float(np.mean(list(by_size.values())))
    by_size["steps"] = _mean(lengths)
    return by_size


def _mean(values: list) -> float | None:
    return float(np.mean(values)) if values else None


def better(score: dict, best: dict) -> bool:
    """More validation success, or as much in fewer steps (a fine-tune that only makes the
    episodes shorter is kept too)."""
    if score["mean"] != best["mean"]:
        return score["mean"] > best["mean"]
    return (
        score["steps"] is not None and best["steps"] is not None and score["steps"] < best["steps"]
    )


def _first_per_size(settings: list[dict]) -> dict:
    """The first kwargs of each fleet size (its validation maps use the default density)."""
    out: dict = {}
    for kw in settings:
        n = (kw.get("generator_kwargs") or {}).get("n_robots")
        if n not in out:
            out[n] = dict(kw)
            if "generator_kwargs" in kw:
                gen = {k: v for k, v in kw["generator_kwargs"].items() if k != "density"}
                out[n]["generator_kwargs"] = gen
    return out


def train(args: Args) -> dict:
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    init = Path(args.init)
    actor, meta0 = load_policy_file(init / "policy.pt" if init.is_dir() else init)
    if not isinstance(actor, GraphPolicy):
        raise ValueError(f"--init {args.init}: a {type(actor).__name__}, not a GraphPolicy")
    env_kwargs = yaml.safe_load(args.env_kwargs) or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"--env-kwargs must be a YAML mapping, got {args.env_kwargs!r}")
    settings = episode_settings(env_kwargs, args.fleet_sizes, args.densities)
    by_size: dict = {}
    for kw in settings:
        by_size.setdefault((kw.get("generator_kwargs") or {}).get("n_robots"), []).append(kw)
    anchor = copy.deepcopy(actor).eval().requires_grad_(False)  # the clone, for anchor_coef
    agent = Agent(actor.train(), args.critic_hidden, args.log_std_init)
    opt_actor = torch.optim.Adam(
        [*agent.actor.parameters(), agent.log_std], lr=args.learning_rate, eps=1e-5
    )
    opt_critic = torch.optim.Adam(agent.critic.parameters(), lr=args.critic_learning_rate)
    counter = [0]
    groups = [Fleets(args, kws, counter) for kws in by_size.values()]
    out = Path(args.out)
    write_json(out / "args.json", {"args": dataclasses.asdict(args), "command": command_line()})
    meta = {
        "view": "graph",
        "method": "bc-graph+mappo",
        "env_id": args.env_id,
        "env_kwargs": env_kwargs,
        "init": str(args.init),
        "init_method": meta0.get("method"),
        "trained_on": {"fleet_sizes": args.fleet_sizes, "densities": args.densities},
        "command": command_line(),
    }

    def save(path: Path, steps: int) -> None:
        net = copy.deepcopy(agent.actor).eval()
        save_policy_file(path, net, {**meta, "env_steps": steps})

    curve: list[dict] = []
    save(out / "policy.pt", 0)
    best = validate(out / "policy.pt", args, settings)
    curve.append({"env_steps": 0, "validation": best})
    print(curve[-1], flush=True)
    steps, rollout, t0 = 0, 0, time.time()
    while steps < args.total_timesteps:
        fleets = groups[rollout % len(groups)]
        t_, b_ = args.num_steps, args.num_envs
        obs = fleets.observe()
        obs_buf = torch.zeros((t_, *obs.shape))
        act_buf = torch.zeros((t_, *obs.shape[:2], agent.log_std.shape[0]))
        logp, rew, done, val = (torch.zeros((t_, b_, *s)) for s in ((obs.shape[1],), (), (), ()))
        ended: list[dict] = []
        for t in range(t_):
            with torch.no_grad():
                d = agent.dist(obs)
                a = d.sample()
                val[t] = agent.value(obs)
            obs_buf[t], act_buf[t], logp[t] = obs, a, d.log_prob(a).sum(-1)
            r, dn, fin = fleets.step(a.clamp(-1.0, 1.0).numpy())
            rew[t], done[t] = torch.as_tensor(r), torch.as_tensor(dn)
            ended += fin
            obs = fleets.observe()
        steps += t_ * b_
        rollout += 1
        with torch.no_grad():
            next_value = agent.value(obs)
        adv, ret = gae(rew, val, next_value, done, args.gamma, args.gae_lambda)
        n_samples = t_ * b_
        flat_obs = obs_buf.reshape(n_samples, *obs.shape[1:])
        flat_act = act_buf.reshape(n_samples, *act_buf.shape[2:])
        flat_logp = logp.reshape(n_samples, -1)
        flat_adv, flat_ret = adv.reshape(-1), ret.reshape(-1)
        warm = rollout <= args.critic_warmup
        with torch.no_grad():  # the clone's actions, only for rollouts that move the actor
            flat_anchor = anchor.raw(flat_obs) if args.anchor_coef and not warm else None
        mb = max(1, n_samples // args.num_minibatches)
        approx_kl = 0.0
        for _ in range(args.update_epochs):
            if not warm and args.target_kl and approx_kl > args.target_kl:
                break
            perm = torch.randperm(n_samples)
            for start in range(0, n_samples, mb):
                idx = perm[start : start + mb]
                v_loss = ((agent.value(flat_obs[idx]) - flat_ret[idx]) ** 2).mean()
                opt_critic.zero_grad()
                v_loss.backward()
                nn.utils.clip_grad_norm_(agent.critic.parameters(), args.max_grad_norm)
                opt_critic.step()
                if warm:
                    continue
                d = agent.dist(flat_obs[idx])
                log_ratio = d.log_prob(flat_act[idx]).sum(-1) - flat_logp[idx]  # (mb, N)
                ratio = log_ratio.exp()
                with torch.no_grad():  # CleanRL's estimator, (ratio - 1) - log ratio
                    approx_kl = max(approx_kl, float(((ratio - 1) - log_ratio).mean()))
                a_ = flat_adv[idx]
                a_ = ((a_ - a_.mean()) / (a_.std() + 1e-8))[:, None]
                clipped = ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)
                pg = torch.max(-a_ * ratio, -a_ * clipped).mean()
                loss = pg - args.ent_coef * d.entropy().sum(-1).mean()
                if args.anchor_coef:
                    loss = loss + args.anchor_coef * ((d.loc - flat_anchor[idx]) ** 2).mean()
                opt_actor.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(
                    [*agent.actor.parameters(), agent.log_std], args.max_grad_norm
                )
                opt_actor.step()
        point = {
            "env_steps": steps,
            "fleet_size": int(obs.shape[1]),
            "episodes": len(ended),
            "success_rate": float(np.mean([e["success"] for e in ended])) if ended else None,
            "return": float(np.mean([e["return"] for e in ended])) if ended else None,
            "success_steps": _mean([e["steps"] for e in ended if e["success"]]),
            "log_std": float(agent.log_std.detach().mean()),
            "approx_kl": approx_kl,
            "critic_only": warm,
            "wall_s": round(time.time() - t0, 1),
        }
        last = steps >= args.total_timesteps
        if not warm and ((args.eval_every and rollout % args.eval_every == 0) or last):
            save(out / "last.pt", steps)
            point["validation"] = score = validate(out / "last.pt", args, settings)
            if better(score, best):
                best = score
                (out / "last.pt").replace(out / "policy.pt")
        curve.append(point)
        write_json(out / "curve.json", curve)
        print(point, flush=True)
    for g in groups:
        g.close()
    return {"env_steps": steps, "best_validation": best, "policy": str(out / "policy.pt")}


if __name__ == "__main__":
    args, runner = parse_args(Args, __doc__.splitlines()[0])
    from train.common import run_seeds

    print(run_seeds(train, args, runner))
