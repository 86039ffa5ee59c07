"""Planar planning against 3D (issue 7): each planar scenario's median planning time over
``academic``'s, measured in the same run; target: at most 2.

The planner alone, as the pipeline (``gcm plan``, the expert) runs it: ``plan_result`` on the
problem of :class:`~baselines.planning.pipeline.PipelineConfig` (margin, resolution) with its
``planner_overrides`` (``relabel_samples`` on) and its planar guide setting
(:mod:`baselines.planning.guide`; ``--guide off`` plans without it, for the comparison). Per
scenario and seed: solved, wall time of ``plan_result`` (the problem is built once per scenario,
outside the timing), iterations, and the raw path's average cost (``GCMObjective.path_cost``). An
unsolved run counts at its full budget (a lower bound of its time). Scenarios run interleaved
seed by seed (academic, then each planar one), so a change of machine load hits all of them
alike; the load average is printed before and after.

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_planar.py --seeds 10 --out out/bench_planar.json
"""

from __future__ import annotations

import argparse
import os
import time

from baselines.planning.pipeline import PipelineConfig, plan_result
from benchmarks.common import command_line, fmt, mean, median, write_json
from benchmarks.machine import machine, machine_info

SCENARIOS = ("academic", "planar_academic", "warehouse", "scenarios/suite/planar_open.yaml")


def run(
    scenarios: list[str], seeds: list[int], cfg: PipelineConfig, time_limit: float, max_it: int
) -> dict:
    problems = {name: cfg.build_problem(name) for name in scenarios}
    runs: dict[str, list[dict]] = {name: [] for name in scenarios}
    for seed in seeds:
        for name in scenarios:
            pb = problems[name]
            t0 = time.perf_counter()
            r = plan_result(
                pb,
                seed,
                planner=cfg.planner,
                sampler=cfg.sampler,
                time_limit=time_limit,
                max_iterations=max_it,
                guide=cfg.planner_guide(),
                **dict(cfg.planner_overrides),
            )
            dt = time.perf_counter() - t0
            cost = pb.objective.path_cost(r.path).mean if r.solved else None
            runs[name].append(
                {
                    "seed": seed,
                    "solved": r.solved,
                    "time_s": dt,
                    "iterations": r.stats.iterations,
                    "raw_cost": cost,
                }
            )
            print(
                f"seed {seed:2d}  {name[-24:]:24s}  {'ok' if r.solved else '--'}  {dt:7.2f} s  "
                f"{r.stats.iterations:7d} it  raw cost {fmt(cost)}",
                flush=True,
            )
    out = {}
    for name in scenarios:
        rs = runs[name]
        out[name] = {
            "runs": rs,
            "solved": sum(x["solved"] for x in rs),
            "median_s": median(x["time_s"] for x in rs),
            "median_iterations": median(x["iterations"] for x in rs),
            "mean_raw_cost": mean(x["raw_cost"] for x in rs),
        }
    base = out[scenarios[0]]["median_s"]
    for name in scenarios:
        out[name]["ratio_to_" + scenarios[0]] = out[name]["median_s"] / base
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (10)")
    ap.add_argument("--time-limit", type=float, default=60.0, help="s per run (60)")
    ap.add_argument("--max-iterations", type=int, default=200_000, help="per run (200 000)")
    ap.add_argument(
        "--scenarios",
        nargs="+",
        default=list(SCENARIOS),
        help="the first is the reference (academic); names or paths",
    )
    ap.add_argument("--guide", choices=("default", "off"), default="default")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    print(machine_info())
    print(command_line("bench_planar.py", argv))
    start = {"loadavg": list(os.getloadavg())}
    cfg = PipelineConfig(guide=False if args.guide == "off" else None)
    res = run(args.scenarios, list(range(args.seeds)), cfg, args.time_limit, args.max_iterations)
    ref = args.scenarios[0]
    print(
        f"\n| scenario | solved | median s | median iterations | mean raw cost | ratio to {ref} |"
    )
    print("|---|---|---|---|---|---|")
    for name, o in res.items():
        print(
            f"| {name} | {o['solved']}/{len(o['runs'])} | {o['median_s']:.2f} | "
            f"{o['median_iterations']:.0f} | {fmt(o['mean_raw_cost'])} | "
            f"{o['ratio_to_' + ref]:.2f} |"
        )
    worst = max(o["ratio_to_" + ref] for name, o in res.items() if name != ref)
    print(
        f"\nworst ratio to {ref}: {worst:.2f} (target <= 2: {'met' if worst <= 2 else 'NOT met'})"
    )
    end = {"loadavg": list(os.getloadavg())}
    print(machine_info())
    if args.out:
        write_json(
            args.out,
            {
                "machine": machine(),
                "start": start,
                "end": end,
                "config": cfg.to_dict(),
                "time_limit": args.time_limit,
                "max_iterations": args.max_iterations,
                "scenarios": res,
                "worst_ratio": worst,
            },
        )
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
