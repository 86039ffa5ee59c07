"""PPO training speed: SB3 PPO through the native ``GCMSB3VecEnv`` vs SB3's ``DummyVecEnv``
over ``gymnasium.make`` envs (the per-env path), same run, same hyper-parameters.

Both sides train ``PPO("MlpPolicy", venv)`` with the same ``--num-envs``, ``--n-steps``,
``--batch-size`` and ``--n-epochs`` on ``--env-id`` (default ``gcm_env/Academic-v1``) from seed 0;
each measurement first learns one rollout (numba compilation, torch start-up), then times
``model.learn`` over ``--timesteps`` more env steps. ``--rounds`` interleaved rounds, best of
each side; torch runs one thread unless ``--torch-threads`` says otherwise (the same for both
sides). Also timed, for the split: the env alone under random actions (the rollout's
share). The headline is the ratio of PPO env-steps per second, target >= 5x; beside it the
bound that PPO's own cost (native PPO time minus its env's) puts on that ratio. The machine and the
load average are printed with the figures.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_vecenv.py [--num-envs 64] [--timesteps 16384]
        [--rounds 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor  # noqa: E402

import gcm_env  # noqa: E402, F401 - registers the ids
from benchmarks.common import command_line, write_json  # noqa: E402
from benchmarks.machine import machine, machine_info  # noqa: E402
from gcm_env.envs.sb3_vec_env import GCMSB3VecEnv  # noqa: E402


def make_native(env_id: str, num_envs: int):
    return VecMonitor(GCMSB3VecEnv(env_id, num_envs, start_noise=0.05))


def make_dummy(env_id: str, num_envs: int):
    return VecMonitor(
        DummyVecEnv([lambda: gym.make(env_id, start_noise=0.05) for _ in range(num_envs)])
    )


def ppo_rate(venv, args) -> float:
    """PPO env-steps per second on ``venv`` after a one-rollout warm-up."""
    venv.seed(0)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        seed=0,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=args.n_steps * venv.num_envs)
    start = model.num_timesteps
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    venv.close()
    return (model.num_timesteps - start) / dt


def env_rate(venv, steps: int) -> float:
    """Env-steps per second of ``venv`` alone under random actions (pool drawn up front)."""
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (16,) + (venv.num_envs,) + venv.action_space.shape)
    pool = pool.astype(np.float32)
    for i in range(5):
        venv.step(pool[i % 16])
    t0 = time.perf_counter()
    for i in range(steps):
        venv.step(pool[i % 16])
    dt = time.perf_counter() - t0
    venv.close()
    return steps * venv.num_envs / dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env-id", default="gcm_env/Academic-v1")
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--n-steps", type=int, default=64, help="PPO rollout length per env")
    ap.add_argument("--batch-size", type=int, default=1024)
    ap.add_argument("--n-epochs", type=int, default=4)
    ap.add_argument("--timesteps", type=int, default=16384, help="timed PPO env steps per side")
    ap.add_argument("--env-steps", type=int, default=100, help="timed vector steps, env only")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--torch-threads", type=int, default=1, help="0: torch's default")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.torch_threads > 0:  # on a shared 2-core machine torch's spinning threads lose
        torch.set_num_threads(args.torch_threads)
    print("machine:", machine_info())
    print(f"torch threads: {torch.get_num_threads()}")
    print("command:", command_line("bench_vecenv.py", argv))
    sides = {"GCMSB3VecEnv (native)": make_native, "DummyVecEnv (per-env)": make_dummy}
    best_ppo: dict[str, float] = {}
    best_env: dict[str, float] = {}
    for _ in range(max(1, args.rounds)):  # interleaved, so load drift hits both alike
        for name, make in sides.items():
            r = ppo_rate(make(args.env_id, args.num_envs), args)
            best_ppo[name] = max(best_ppo.get(name, 0.0), r)
            r = env_rate(make(args.env_id, args.num_envs), args.env_steps)
            best_env[name] = max(best_env.get(name, 0.0), r)
    load_after = os.getloadavg()
    print(
        f"{args.env_id}, {args.num_envs} envs, PPO n_steps={args.n_steps} "
        f"batch_size={args.batch_size} n_epochs={args.n_epochs}; best of {args.rounds} rounds"
    )
    print(f"{'vec env':26s} {'PPO steps/s':>12s} {'env steps/s':>12s}")
    for name in sides:
        print(f"{name:26s} {best_ppo[name]:12,.0f} {best_env[name]:12,.0f}")
    native, dummy = sides
    ratio_ppo = best_ppo[native] / best_ppo[dummy]
    ratio_env = best_env[native] / best_env[dummy]
    print(f"PPO steps/s native / per-env: {ratio_ppo:.2f}x (target >= 5x: "
          f"{'met' if ratio_ppo >= 5 else 'MISSED'}); env alone: {ratio_env:.2f}x")  # fmt: skip
    # Amdahl: what PPO itself costs per step (native PPO minus its env alone) bounds the ratio
    # that any env, however fast, could reach against the per-env path.
    ppo_own = 1.0 / best_ppo[native] - 1.0 / best_env[native]
    bound = (1.0 / best_ppo[dummy]) / ppo_own if ppo_own > 0 else float("inf")
    print(f"PPO's own cost {ppo_own * 1e6:.1f} us/step (native PPO minus its env alone): "
          f"an infinitely fast env would reach {bound:.2f}x")  # fmt: skip
    print("load average after: " + ", ".join(f"{x:.2f}" for x in load_after))
    if args.json is not None:
        write_json(
            args.json,
            {
                "machine": machine(),
                "args": vars(args) | {"json": str(args.json)},
                "ppo_steps_per_s": best_ppo,
                "env_steps_per_s": best_env,
                "ratio_ppo": ratio_ppo,
                "ratio_env": ratio_env,
                "ppo_own_us_per_step": ppo_own * 1e6,
                "ratio_bound_infinitely_fast_env": bound,
                "loadavg_after": list(load_after),
            },
            indent=2,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
