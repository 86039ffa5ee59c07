"""BenchMARL MAPPO collection speed on RandomForest-v1 (every fleet its own map): the TorchRL env
over gymnasium's ``SyncVectorEnv`` (``GcmTorchEnv``, what ``GcmTask.RANDOMFOREST`` runs) against
TorchRL's ``PettingZooWrapper`` over ``gcm_env.parallel_env`` batched in BenchMARL's
``SerialEnv`` (``pettingzoo_torchrl_env``, what it ran before), same fleets, batch and model,
in the same run.

Both sides build the same BenchMARL ``Experiment`` as ``bench_marl_throughput.py`` (MAPPO, MLP
actor and critic) and time its collector over ``--batches`` batches after one warm-up batch,
in ``--rounds`` interleaved rounds, best of each side. The headline is the sync path's frames
per second over the PettingZoo path's.

Usage::

    OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/bench_torchrl_paths.py
        [--n-envs 10] [--frames-per-batch 2000] [--batches 2] [--rounds 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_marl_throughput import interleaved_rounds  # noqa: E402
from benchmarks.common import command_line, write_json  # noqa: E402
from benchmarks.machine import machine, machine_info  # noqa: E402
from gcm_env.benchmarl import GcmTask, GcmTaskClass, pettingzoo_torchrl_env  # noqa: E402


class PettingZooPath(GcmTaskClass):
    """A GCM task built through the PettingZoo path (module level: BenchMARL pickles it)."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        cfg = self.config
        return lambda: pettingzoo_torchrl_env(
            cfg["env_id"], max_steps=cfg["max_steps"], seed=seed, device=device,
            **cfg["env_kwargs"],
        )  # fmt: skip


def _pettingzoo_task() -> PettingZooPath:
    """``GcmTask.RANDOMFOREST`` built through the PettingZoo path instead."""
    task = GcmTask.RANDOMFOREST.get_from_yaml()
    return PettingZooPath(name=task.name, config=task.config)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n-envs", type=int, default=10, help="fleets per batch")
    p.add_argument("--frames-per-batch", type=int, default=2000)
    p.add_argument("--batches", type=int, default=2)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--out", default="out/bench_torchrl_paths", help="BenchMARL's scratch folder")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    sides = {"sync": GcmTask.RANDOMFOREST.get_from_yaml(), "pettingzoo": _pettingzoo_task()}
    print(f"# {machine_info()}")
    print(f"# {command_line('bench_torchrl_paths.py', argv)}")
    runs = interleaved_rounds(sides, args)
    best = {k: max(r["fps_wall"] for r in v) for k, v in runs.items()}
    doc = {
        "command": command_line("bench_torchrl_paths.py", argv),
        "machine": machine(),
        "load_average": os.getloadavg(),
        "n_envs": args.n_envs,
        "frames_per_batch": args.frames_per_batch,
        "runs": runs,
        "ratio_fps_wall": best["sync"] / best["pettingzoo"],
    }
    print(
        f"RandomForest-v1, {args.n_envs} fleets per batch: sync {best['sync']:.0f} frames/s, "
        f"PettingZoo path {best['pettingzoo']:.0f}: {doc['ratio_fps_wall']:.2f}x; "
        f"load average {doc['load_average']}"
    )
    if args.json:
        write_json(args.json, doc)
    return doc


if __name__ == "__main__":
    main()
