"""PPO (stable-baselines3) on the native vector env of the GCM ids, in one file.

One centralised policy commands the whole fleet from the env's flat observation. Training runs
on :func:`gcm_env.envs.sb3_vec_env.make_sb3_vec_env` (every fleet stepped in one batch) for
the ids with a native vector env, or on SB3's ``make_vec_env`` (one env per fleet) with
``--vec dummy`` and for the ids without one.

    python train/ppo.py --env-id gcm_env/Academic-v1 --total-timesteps 1000000 --out runs/ppo
    python train/ppo.py --seeds 1 2 3 --workers 2 --out runs/ppo      # or --ray [ADDRESS]
    gcm evaluate runs/ppo --env gcm_env/Academic-v1 --seeds 2000000-2000099

``--curriculum true`` starts episodes along the path near the goal first (the env's start
curriculum) and raises its difficulty linearly from 0 to 1 over ``--curriculum-fraction`` of
the budget. Every ``--eval-every`` env steps the deterministic actor is exported and run on
the first ``--curve-episodes`` of :data:`~baselines.data.evaluate.VALIDATION_SEEDS` (the learning
curve: success against env steps) and a checkpoint is written. Outputs under ``--out``:
``policy.pt`` (the deterministic actor, for ``gcm evaluate``), ``model.zip`` (the SB3 model,
to resume or fine-tune), ``args.json``, ``curve.json``, ``eval.json`` and TensorBoard logs
under ``tb/`` (SB3's ``rollout/success_rate``, losses, ``eval/success_rate``).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from baselines.data.evaluate import TRAIN_SEED_LIMIT, VALIDATION_SEEDS, evaluate  # noqa: E402
from baselines.policies import policy_nets as nets  # noqa: E402
from gcm_env.atomic import atomic_output  # noqa: E402
from train.common import command_line, parse_args, run_seeds, write_json  # noqa: E402


@dataclass
class Args:
    env_id: str = "gcm_env/Academic-v1"
    """the Gymnasium id to train on"""
    env_kwargs: str = "{start_noise: 0.1}"
    """YAML mapping of gymnasium.make arguments of the training envs"""
    total_timesteps: int = 1_000_000
    """environment steps of training, summed over the parallel envs"""
    seed: int = 1
    """seed of the policy; the training envs get seeds derived from it (below 1e6)"""
    out: str = "runs/ppo"
    """output folder"""
    num_envs: int = 16
    """fleets simulated in parallel"""
    vec: str = "native"
    """native (the batched vector env) or dummy (SB3's make_vec_env, one env per fleet)"""
    curriculum: bool = False
    """use the env's start curriculum, difficulty raised linearly from 0 to 1"""
    curriculum_fraction: float = 0.5
    """fraction of the budget over which the curriculum reaches difficulty 1"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    n_steps: int = 128
    """steps per env per rollout"""
    batch_size: int = 512
    """minibatch size"""
    n_epochs: int = 5
    """optimisation epochs per rollout"""
    gamma: float = 0.99
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_range: float = 0.2
    """PPO clipping"""
    ent_coef: float = 0.0
    """entropy bonus"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layers of the actor and of the critic (tanh)"""
    log_std_init: float = -0.5
    """initial log standard deviation of the Gaussian actions"""
    eval_every: int = 100_000
    """env steps between learning-curve evaluations and checkpoints (0: only at the end)"""
    curve_episodes: int = 5
    """episodes per learning-curve point"""
    eval_episodes: int = 20
    """episodes of the final evaluation (VALIDATION_SEEDS)"""
    eval_env_kwargs: str = ""
    """YAML mapping for the evaluations (default: --env-kwargs)"""
    threads: int = 1
    """torch CPU threads"""


# ----------------------------------------------------------------------------- pieces


def yaml_mapping(text: str, flag: str) -> dict[str, Any]:
    """A YAML mapping from a flag's text (empty: {}); ``ValueError`` naming the flag."""
    value = yaml.safe_load(text) if text else {}
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{flag} must be a YAML mapping, got {text!r}")
    return value


def env_seed(seed: int) -> int:
    """Seed of the first training env of a run (env i gets it + i): below ``TRAIN_SEED_LIMIT``."""
    return (seed * 10_007) % (TRAIN_SEED_LIMIT - 100_000)


def make_venv(args: Args, env_kwargs: dict[str, Any]):
    """The training VecEnv (native batched when the id has one and ``--vec native``)."""
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    if args.vec not in ("native", "dummy"):
        raise ValueError(f"--vec must be native or dummy, got {args.vec!r}")
    if args.vec == "native" and gym.spec(args.env_id).vector_entry_point is not None:
        from gcm_env.envs.sb3_vec_env import make_sb3_vec_env

        return make_sb3_vec_env(args.env_id, args.num_envs, seed=env_seed(args.seed), **env_kwargs)
    return make_vec_env(
        args.env_id, n_envs=args.num_envs, seed=env_seed(args.seed), env_kwargs=env_kwargs
    )


def set_curriculum(venv: Any, difficulty: float) -> None:
    """Set the start-curriculum difficulty of every env behind an SB3 VecEnv."""
    base = venv.unwrapped
    if hasattr(base, "set_curriculum_difficulty"):
        base.set_curriculum_difficulty(difficulty)
    else:
        for env in base.envs:
            env.unwrapped.set_curriculum_difficulty(difficulty)


def export(model: Any, args: Args, out: Path, meta: dict[str, Any]) -> None:
    """Write the deterministic actor (``policy.pt``) and the SB3 model (``model.zip``)."""
    net = nets.CentralMLP.from_sb3(model.policy, args.hidden)
    nets.save_policy_file(out / "policy.pt", net, {**meta, "env_steps": model.num_timesteps})
    with atomic_output(out / "model.zip") as tmp:
        model.save(tmp)


def make_callback(args: Args, out: Path, meta: dict, eval_kwargs: dict, t0: float, curve: list):
    """SB3 callback: curriculum schedule, learning-curve evaluations, checkpoints, progress."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Callback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = args.eval_every
            self.bar = None

        def _on_training_start(self) -> None:
            if sys.stderr.isatty():
                from tqdm import tqdm

                self.bar = tqdm(total=args.total_timesteps, desc=f"{meta['method']}", unit="step")

        def _on_rollout_start(self) -> None:
            if args.curriculum:
                horizon = max(1.0, args.curriculum_fraction * args.total_timesteps)
                d = min(1.0, self.num_timesteps / horizon)
                set_curriculum(self.training_env, d)
                self.logger.record("train/curriculum_difficulty", d)

        def _on_step(self) -> bool:
            if self.bar is not None:
                self.bar.n = self.num_timesteps
                self.bar.refresh()
            if args.eval_every and self.num_timesteps >= self.next_eval:
                self.next_eval += args.eval_every
                export(self.model, args, out, meta)
                seeds = VALIDATION_SEEDS[: args.curve_episodes]
                s = evaluate(str(out / "policy.pt"), args.env_id, seeds, eval_kwargs)["summary"]
                curve.append(
                    {
                        "env_steps": self.num_timesteps,
                        "success_rate": s["success_rate"],
                        "violation_rate": s["violation_rate"],
                        "mean_return": s["mean_return"],
                        "train_s": time.perf_counter() - t0,
                    }
                )
                self.logger.record("eval/success_rate", s["success_rate"])
                self.logger.record("eval/mean_return", s["mean_return"])
                write_json(out / "curve.json", curve)
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return Callback()


# ----------------------------------------------------------------------------- training


def train_one(args: Args, setup: Callable[[Any, Args], list] | None = None) -> dict:
    """One PPO run; ``setup(model, args)`` (BC+PPO) may change the model and add callbacks."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    method = "ppo" if setup is None else "bc-ppo"
    write_json(out / "args.json", {**asdict(args), "command": command_line()})
    env_kwargs = yaml_mapping(args.env_kwargs, "--env-kwargs")
    eval_kwargs = yaml_mapping(args.eval_env_kwargs, "--eval-env-kwargs") or dict(env_kwargs)
    if args.curriculum:
        env_kwargs["curriculum"] = {"difficulty": 0.0}

    # 1. environments and agent
    venv = make_venv(args, env_kwargs)
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=args.learning_rate,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        ent_coef=args.ent_coef,
        policy_kwargs={
            "net_arch": {"pi": list(args.hidden), "vf": list(args.hidden)},
            "activation_fn": torch.nn.Tanh,
            "log_std_init": args.log_std_init,
        },
        tensorboard_log=str(out / "tb"),
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    callbacks = setup(model, args) if setup is not None else []
    meta = {"view": "central", "method": method, "env_id": args.env_id, "seed": args.seed}
    meta["command"] = command_line()
    # the observation options it was trained with (gcm evaluate names them when they differ)
    meta["env_kwargs"] = {k: v for k, v in env_kwargs.items() if k != "curriculum"}

    # 2. train, with the learning curve
    curve: list[dict] = []
    t0 = time.perf_counter()
    callback = make_callback(args, out, meta, eval_kwargs, t0, curve)
    model.learn(args.total_timesteps, callback=[callback, *callbacks], tb_log_name=method)
    train_s = time.perf_counter() - t0
    export(model, args, out, meta)
    venv.close()

    # 3. final evaluation on validation seeds
    seeds = VALIDATION_SEEDS[: args.eval_episodes]
    result = evaluate(str(out / "policy.pt"), args.env_id, seeds, eval_kwargs)
    summary = {
        **result["summary"],
        "method": method,
        "seed": args.seed,
        "env_steps": int(model.num_timesteps),
        "train_s": train_s,
        "steps_per_s": model.num_timesteps / train_s,
    }
    if curve and curve[-1]["env_steps"] == model.num_timesteps:
        curve.pop()  # the final evaluation replaces a curve point at the same step
    curve.append(
        {
            "env_steps": int(model.num_timesteps),
            "success_rate": summary["success_rate"],
            "violation_rate": summary["violation_rate"],
            "mean_return": summary["mean_return"],
            "train_s": train_s,
            "episodes": summary["episodes"],
        }
    )
    write_json(out / "curve.json", curve)
    write_json(out / "eval.json", {"summary": summary, "episodes": result["episodes"]})
    return summary


def main(argv: list[str] | None = None) -> None:
    args, runner = parse_args(Args, __doc__.split("\n\n")[0], argv)
    for summary in run_seeds(train_one, args, runner):
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
