"""Paths and trajectories a fleet can follow (issue 7, item 1): the pipeline against NEB alone.

Part 1, ``academic`` seeds 0-9 (``--seeds``): one :func:`baselines.planning.pipeline.run_pipeline`
per seed (margin, NEB 10, shortcut rounds, blended trajectory). From the same run, so on the same
raw path, "NEB 10 alone" is the NEB stage's path and "today's trajectory" is that path under
the old time law (``time_parameterise``, ``corner_jump = 0``: a stop at every bent corner).
Per seed: trajectory durations and their ratio (target <= 0.5), mean robot path length and its
ratio (target <= 0.75), average cost (target: no higher than NEB 10), peak speed, env steps at
``dt = 0.1``.

Part 2, planning time of every planar scenario against ``academic`` in the same run
(``--plan-seeds``, default 0-4): the planner alone (``plan_result``, the pipeline's planner
settings), median wall time and iterations; target: each planar median at most twice
``academic``'s.

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_paths.py --out out/bench_paths.json

The machine and its load average are printed at the start and the end.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from baselines.planning.pipeline import PipelineConfig, run_pipeline
from baselines.planning.trajectory import TrajectoryLimits, time_parameterise
from benchmarks import bench_planar
from benchmarks.common import command_line, fmt, mean, write_json
from benchmarks.machine import machine, machine_info
from gcm_env.scenario import list_scenarios, load_scenario


def robot_length(path: np.ndarray) -> float:
    """Mean over robots of each robot's path length, m."""
    return float(np.linalg.norm(np.diff(path[..., :3], axis=0), axis=-1).sum(0).mean())


def peak_speed(traj, dt: float = 0.01) -> float:
    ts = np.arange(0.0, traj.duration, dt)
    return float(np.linalg.norm(traj.velocity(ts)[..., :3], axis=-1).max()) if len(ts) else 0.0


def part_paths(seeds: list[int], cfg: PipelineConfig) -> list[dict]:
    problem = cfg.build_problem("academic")
    old_limits = TrajectoryLimits(
        v_max=cfg.limits.v_max, a_max=cfg.limits.a_max, yaw_rate_max=cfg.limits.yaw_rate_max
    )
    rows = []
    print(
        "seed  today_s  new_s  ratio  neb_len_m  len_m  ratio  neb_cost  cost  peak_m/s  "
        "steps  pipeline_s"
    )
    for seed in seeds:
        r = run_pipeline(problem, cfg, seed=seed)
        if not r.solved:
            print(f"{seed:4d}  no path: {r.failure}")
            rows.append({"seed": seed, "solved": False, "failure": r.failure})
            continue
        today = time_parameterise(r.smoothed, old_limits).duration
        new = r.trajectory.duration
        c = r.stats["costs"]
        row = {
            "seed": seed,
            "solved": True,
            "today_duration_s": today,
            "duration_s": new,
            "duration_ratio": new / today,
            "neb_length_m": robot_length(r.smoothed),
            "length_m": robot_length(r.path),
            "neb_cost": c["smoothed"]["mean"],
            "cost": c["path"]["mean"],
            "peak_speed": peak_speed(r.trajectory),
            "today_peak_speed": peak_speed(time_parameterise(r.smoothed, old_limits)),
            "steps_dt_0.1": int(np.ceil(new / 0.1)),
            "today_steps_dt_0.1": int(np.ceil(today / 0.1)),
            "timings": r.stats["timings"],
            "trajectory": r.stats["trajectory"],
        }
        row["length_ratio"] = row["length_m"] / row["neb_length_m"]
        rows.append(row)
        print(
            f"{seed:4d}  {today:7.1f}  {new:5.1f}  {row['duration_ratio']:5.2f}  "
            f"{row['neb_length_m']:9.2f}  {row['length_m']:5.2f}  {row['length_ratio']:5.2f}  "
            f"{row['neb_cost']:8.3f}  {row['cost']:5.3f}  {row['peak_speed']:8.2f}  "
            f"{row['steps_dt_0.1']:5d}  {r.stats['timings']['total']:10.2f}",
            flush=True,
        )
    ok = [x for x in rows if x["solved"]]
    print(
        f"mean  {fmt(mean(x['today_duration_s'] for x in ok), 1)}  "
        f"{fmt(mean(x['duration_s'] for x in ok), 1)}  "
        f"{fmt(mean(x['duration_ratio'] for x in ok))}  "
        f"{fmt(mean(x['neb_length_m'] for x in ok))}  {fmt(mean(x['length_m'] for x in ok))}  "
        f"{fmt(mean(x['length_ratio'] for x in ok))}  {fmt(mean(x['neb_cost'] for x in ok), 3)}  "
        f"{fmt(mean(x['cost'] for x in ok), 3)}"
    )
    print(
        f"targets: duration ratio <= 0.5 on {sum(x['duration_ratio'] <= 0.5 for x in ok)}/"
        f"{len(ok)} seeds; length ratio <= 0.75 on {sum(x['length_ratio'] <= 0.75 for x in ok)}/"
        f"{len(ok)}; cost <= NEB 10 on {sum(x['cost'] <= x['neb_cost'] for x in ok)}/{len(ok)}"
    )
    return rows


def part_planning(seeds: list[int], cfg: PipelineConfig, time_limit: float) -> dict:
    """Every planar scenario's median planning time against ``academic``'s, same run: the
    measurement of ``benchmarks/bench_planar.py`` over the registered planar scenarios."""
    names = ["academic"] + [n for n in list_scenarios() if load_scenario(n).planar is not None]
    out = bench_planar.run(names, seeds, cfg, time_limit, cfg.max_iterations)
    for name in names[1:]:
        print(f"{name}: median planning time {out[name]['ratio_to_academic']:.2f}x academic's")
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="academic seeds 0..N-1 (10)")
    ap.add_argument("--plan-seeds", type=int, default=5, help="planning seeds 0..N-1 (5)")
    ap.add_argument("--plan-time-limit", type=float, default=120.0, help="s per planning run")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args(argv)
    print(machine_info())
    print(command_line("bench_paths.py", argv))
    start = {"loadavg": list(os.getloadavg())}
    cfg = PipelineConfig(time_limit=120.0)
    rows = part_paths(list(range(args.seeds)), cfg)
    plans = part_planning(list(range(args.plan_seeds)), cfg, args.plan_time_limit)
    print(machine_info())
    if args.out:
        write_json(
            args.out,
            {
                "machine": machine(),
                "start": start,
                "config": cfg.to_dict(),
                "paths": rows,
                "planning": plans,
            },
        )
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
