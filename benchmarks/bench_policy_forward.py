"""One acting step of a saved policy: the numpy forward (what ``gcm evaluate`` runs) against the
torch forward of the same network, per fleet size, in one run.

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_policy_forward.py [--policy
models/graph_bc_randomforest_detour3] [--robots 3 4 6 8 10 20] [--repeat 300] [--json OUT]``.
For each fleet size, the per-robot rows of one RandomForest-v1 reset (``generator_kwargs={n_robots:
N}``, the policy's ``task_config``) go through both forwards ``--repeat`` times, one torch thread
(as ``gcm evaluate`` ran before); best of three rounds, microseconds per step, the largest
difference between the two outputs, and torch's time over numpy's. A central policy reads the
flat observation instead (its own fleet size only).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

import gcm_env  # noqa: F401  (registers the ids)
from baselines.policies.numpy_nets import numpy_forward
from baselines.policies.policy_nets import load_policy_file
from benchmarks.common import best_time, command_line, write_json
from benchmarks.machine import machine, machine_info


def best_us(fn, x, repeat: int, rounds: int = 3) -> float:
    """Microseconds per call of ``fn(x)``: the best of ``rounds`` rounds of ``repeat`` calls."""

    def calls() -> None:
        for _ in range(repeat):
            fn(x)

    fn(x)  # warm
    return best_time(calls, rounds) / repeat * 1e6


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="models/graph_bc_randomforest_detour3")
    p.add_argument("--robots", type=int, nargs="+", default=[3, 4, 6, 8, 10, 20])
    p.add_argument("--repeat", type=int, default=300)
    p.add_argument("--json", default="")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    path = args.policy if args.policy.endswith(".pt") else f"{args.policy}/policy.pt"
    net, meta = load_policy_file(path)
    net.eval()
    fast = numpy_forward(net)
    task_config = dict((meta.get("env_kwargs") or {}).get("task_config") or {})
    central = meta.get("view") == "central"

    def slow(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return net(torch.as_tensor(x)).numpy()

    print(f"# {machine_info()}")
    print(f"# {command_line('bench_policy_forward.py', argv)}")
    print("robots | numpy, us/step | torch, us/step | torch / numpy | max |difference|")
    rows = []
    for n in [None] if central else args.robots:
        kwargs = {"task_config": task_config} if task_config else {}
        if n is not None:
            kwargs["generator_kwargs"] = {"n_robots": n}
        env = gym.make(meta.get("env_id") if central else "gcm_env/RandomForest-v1", **kwargs)
        obs, _ = env.reset(seed=0)
        sim = env.unwrapped.sim
        x = obs[None] if central else sim.task.observe_agents(sim.state, sim.track.connected)
        x = np.asarray(x, dtype=np.float32)
        env.close()
        numpy_us, torch_us = best_us(fast, x, args.repeat), best_us(slow, x, args.repeat)
        diff = float(np.abs(fast(x) - slow(x)).max())
        rows.append({"robots": n, "numpy_us": numpy_us, "torch_us": torch_us, "max_diff": diff})
        label = "its own" if n is None else n
        ratio = torch_us / numpy_us
        print(f"{label} | {numpy_us:.0f} | {torch_us:.0f} | {ratio:.2f}x | {diff:.1e}")
    if args.json:
        write_json(args.json, {"machine": machine(), "policy": args.policy, "rows": rows})


if __name__ == "__main__":
    main()
