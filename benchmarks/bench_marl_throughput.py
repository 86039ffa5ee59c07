"""BenchMARL MAPPO collection speed: our task (``GcmTask``) against VMAS ``navigation`` with the
same fleet size, batch and model, in the same run.

Both sides build a BenchMARL ``Experiment`` (MAPPO, MLP actor and critic, the same
``--n-envs`` fleets per collector batch, ``--frames-per-batch``), then time the experiment's
own collector (policy forward, env step, TorchRL's bookkeeping: what ``Experiment.run`` spends
collecting) over ``--batches`` batches after one warm-up batch. ``--rounds`` interleaved
rounds (ours, VMAS, ours, ...), best of each side, as frames per wall second and per CPU
second of the process (the latter is the steadier figure on a shared machine). The headline is
our frames/s over VMAS's, target >= 2x. VMAS is ``pip install vmas`` (the ``bench`` extra).

``--n-envs`` takes a comma-separated list to measure the ratio at several batch widths in one
run (BenchMARL's own default is 10 fleets per batch, ``on_policy_n_envs_per_worker``, at 6000
frames per batch): the ratio depends on it, because TorchRL's per-step and per-reset
bookkeeping, which both sides pay, weighs more against VMAS's batched torch step the wider the
batch.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_marl_throughput.py [--task academic]
        [--n-envs 10,60] [--frames-per-batch 6000] [--batches 3] [--rounds 2] [--json OUT]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import command_line, write_json  # noqa: E402
from benchmarks.machine import machine, machine_info  # noqa: E402


def _experiment(task, args, folder: Path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = args.frames_per_batch * (args.batches + 1)
    cfg.on_policy_collected_frames_per_batch = args.frames_per_batch
    cfg.on_policy_n_envs_per_worker = args.n_envs
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.save_folder = str(folder)
    folder.mkdir(parents=True, exist_ok=True)
    mlp = MlpConfig.get_from_yaml()
    return Experiment(
        task=task,
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=mlp,
        critic_model_config=mlp,
        seed=0,
        config=cfg,
    )


def _time_collection(task, args, folder: Path) -> dict:
    """Frames per wall and per CPU second of the experiment's collector, after one batch."""
    exp = _experiment(task, args, folder)
    it = iter(exp.collector)
    next(it)  # warm-up: numba caches, torch start-up, first resets
    frames, wall, cpu = 0, time.perf_counter(), time.process_time()
    for _ in range(args.batches):
        frames += next(it).numel()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    exp.collector.shutdown()
    return {"frames": frames, "fps_wall": frames / wall, "fps_cpu": frames / cpu}


def interleaved_rounds(sides: dict, args, label: str = "") -> dict[str, list[dict]]:
    """``args.rounds`` rounds of each side's collection in turn (ours, the peer, ours, ...):
    side name -> one :func:`_time_collection` result per round."""
    runs: dict[str, list[dict]] = {k: [] for k in sides}
    for r in range(args.rounds):
        for name, task in sides.items():
            res = _time_collection(task, args, Path(args.out) / f"{name}_{label}{r}")
            runs[name].append(res)
            print(f"{label}round {r}, {name}: {res}", flush=True)
    return runs


def _compare(sides: dict, args, n_envs: int) -> dict:
    """Interleaved rounds of each side at ``n_envs`` fleets per batch; the ratios of the best."""
    args = argparse.Namespace(**{**vars(args), "n_envs": n_envs})
    runs = interleaved_rounds(sides, args, label=f"{n_envs} envs, ")
    best = {k: max(v, key=lambda x: x["fps_cpu"]) for k, v in runs.items()}
    return {
        "n_envs": n_envs,
        "runs": runs,
        "ratio_fps_wall": max(r["fps_wall"] for r in runs["gcm"])
        / max(r["fps_wall"] for r in runs["vmas_navigation"]),
        "ratio_fps_cpu": best["gcm"]["fps_cpu"] / best["vmas_navigation"]["fps_cpu"],
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="academic", help="GcmTask member, lower case")
    p.add_argument("--n-envs", default="60", help="fleets per batch, comma-separated")
    p.add_argument("--frames-per-batch", type=int, default=6000)
    p.add_argument("--batches", type=int, default=3)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--out", default="out/bench_marl", help="BenchMARL's scratch folder")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    try:
        widths = [int(v) for v in args.n_envs.split(",")]
    except ValueError:
        p.error(f"--n-envs: expected comma-separated integers, got {args.n_envs!r}")
    if any(w < 1 for w in widths):
        p.error(f"--n-envs: every width must be >= 1, got {args.n_envs!r}")
    import torch
    from benchmarl.environments import VmasTask

    from gcm_env.benchmarl import GcmTask

    torch.set_num_threads(1)
    ours = GcmTask[args.task.upper()].get_from_yaml()
    n_agents = 4
    vmas = VmasTask.NAVIGATION.get_from_yaml()
    vmas.config["n_agents"] = n_agents
    sides = {"gcm": ours, "vmas_navigation": vmas}
    print(f"# {machine_info()}")
    print(f"# {command_line('bench_marl_throughput.py', argv)}")
    results = [_compare(sides, args, w) for w in widths]
    doc = {
        "command": command_line("bench_marl_throughput.py", argv),
        "machine": machine(),
        "load_average": os.getloadavg(),
        "task": args.task,
        "n_agents": n_agents,
        "frames_per_batch": args.frames_per_batch,
        "widths": results,
    }
    print(f"gcm/{args.task} vs vmas/navigation, {n_agents} agents, {args.frames_per_batch} frames")
    print("fleets per batch | gcm frames/s | vmas frames/s | ratio (wall) | ratio (CPU)")
    for res in results:
        fps = {k: max(r["fps_wall"] for r in v) for k, v in res["runs"].items()}
        print(
            f"{res['n_envs']} | {fps['gcm']:.0f} | {fps['vmas_navigation']:.0f} | "
            f"{res['ratio_fps_wall']:.2f}x | {res['ratio_fps_cpu']:.2f}x"
        )
    print(f"load average {doc['load_average']}")
    if args.json:
        write_json(args.json, doc)
    return doc


if __name__ == "__main__":
    main()
