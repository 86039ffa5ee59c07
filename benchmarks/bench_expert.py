"""The planner expert in the envs, and the throughput of ``gcm demos``.

1. Expert episodes (seeds ``0 .. episodes-1``) on each id: success rate, hard-constraint
   violations, episodes with a step below ``lambda2_min``, episode length (mean, 95th
   percentile, and the ``max_episode_steps`` that would be 1.5x it), planning time per episode.
2. ``gcm demos`` throughput on ``Academic-v0`` (episodes/min) with 1 and 2 workers, same run,
   and their ratio.

Run by hand (not part of the test suite)::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_expert.py --episodes 100 --out out/bench_expert
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from baselines.data.demos import make_demos
from baselines.data.demos_worker import record_task, warm_up
from baselines.data.parallel import TaskError, TaskTimeout, run_tasks
from baselines.policies.expert import ExpertConfig
from benchmarks.machine import machine_info

IDS = (
    "gcm_env/Academic-v0",
    "gcm_env/Forest-v0",
    "gcm_env/RandomForest-v0",
    "gcm_env/PlanarAcademic-v0",
    "gcm_env/PlanarAcademicDiffDrive-v0",
    "gcm_env/PlanarWarehouse-v0",
)


def expert_episodes(env_id: str, episodes: int, workers: int) -> dict:
    """Run the expert for seeds 0..episodes-1 with no time limit but 5x the registered one."""
    import gymnasium as gym

    import gcm_env  # noqa: F401

    registered = gym.spec(env_id).max_episode_steps
    # A generous limit here, so the figures show what the expert needs, not where it is cut.
    kwargs = {"max_episode_steps": 5 * registered}
    tasks = [(env_id, kwargs, seed, ExpertConfig()) for seed in range(episodes)]
    rows = [None] * episodes
    t0 = time.perf_counter()
    for i, rec in run_tasks(record_task, tasks, workers=workers, initializer=warm_up):
        if isinstance(rec, TaskError | TaskTimeout):
            raise RuntimeError(f"{env_id} seed {i}: {rec}")
        rows[i] = {
            "seed": rec.seed,
            "success": rec.success,
            "violation": rec.violation,
            "cause": rec.infos["cause"][-1].decode() or "time limit",
            "low_lambda2_steps": rec.low_lambda2_steps,
            "min_lambda2": float(rec.infos["lambda2"].min()),
            "steps": rec.steps,
            "planning_s": rec.planning_s,
            "plans": rec.plans,
            "wall_s": rec.wall_s,
        }
    wall = time.perf_counter() - t0
    steps = np.array([r["steps"] for r in rows])
    plan = np.array([r["planning_s"] for r in rows])
    ok = [r for r in rows if r["success"] and r["low_lambda2_steps"] == 0]
    p95 = float(np.percentile(steps, 95))
    return {
        "env_id": env_id,
        "episodes": episodes,
        "success_rate": len(ok) / episodes,
        "violations": sum(r["violation"] for r in rows),
        "low_lambda2_episodes": sum(r["low_lambda2_steps"] > 0 for r in rows),
        "steps_mean": float(steps.mean()),
        "steps_p95": p95,
        "registered_max_episode_steps": registered,
        "needed_max_episode_steps": math.ceil(1.5 * p95),
        "planning_s_mean": float(plan.mean()),
        "planning_s_median": float(np.median(plan)),
        "planning_s_p95": float(np.percentile(plan, 95)),
        "replanned_episodes": sum(r["plans"] > 1 for r in rows),
        "causes": {c: sum(r["cause"] == c for r in rows) for c in {r["cause"] for r in rows}},
        "wall_s": wall,
        "rows": rows,
    }


def demos_throughput(episodes: int, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as root:
        t0 = time.perf_counter()
        s = make_demos(
            "gcm_env/Academic-v0",
            episodes=episodes,
            dataset_id="bench/academic-v0",
            root=root,
            workers=workers,
        )
        wall = time.perf_counter() - t0
    return {
        "workers": workers,
        "episodes": episodes,
        "kept": s.kept,
        "wall_s": wall,
        "episodes_per_min": episodes / wall * 60,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--ids", nargs="*", default=list(IDS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--demo-episodes", type=int, default=20)
    ap.add_argument("--skip-demos", action="store_true")
    ap.add_argument("--out", default="out/bench_expert", help="writes OUT.json and OUT.md")
    args = ap.parse_args(argv)
    info = machine_info()
    print(f"machine: {info}", flush=True)
    results = {"machine": info, "experts": [], "demos": []}
    lines = [
        "| id | success | violations | low-lambda2 episodes | steps mean / p95 | "
        "max_episode_steps registered / 1.5 p95 | planning s mean / median / p95 | replans |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for env_id in args.ids:
        r = expert_episodes(env_id, args.episodes, args.workers)
        results["experts"].append(r)
        line = (
            f"| `{env_id}` | {100 * r['success_rate']:.0f} % | {r['violations']} | "
            f"{r['low_lambda2_episodes']} | {r['steps_mean']:.0f} / {r['steps_p95']:.0f} | "
            f"{r['registered_max_episode_steps']} / {r['needed_max_episode_steps']} | "
            f"{r['planning_s_mean']:.2f} / {r['planning_s_median']:.2f} / "
            f"{r['planning_s_p95']:.2f} | {r['replanned_episodes']} |"
        )
        lines.append(line)
        print(line, f"causes {r['causes']} wall {r['wall_s']:.0f} s", flush=True)
    if not args.skip_demos:
        lines += [
            "",
            "| gcm demos Academic-v0 | episodes | wall s | episodes/min |",
            "|---|---|---|---|",
        ]
        for w in (1, 2):
            d = demos_throughput(args.demo_episodes, w)
            results["demos"].append(d)
            lines.append(
                f"| {w} worker(s) | {d['episodes']} | {d['wall_s']:.1f} | "
                f"{d['episodes_per_min']:.1f} |"
            )
            print(lines[-1], flush=True)
        ratio = results["demos"][1]["episodes_per_min"] / results["demos"][0]["episodes_per_min"]
        results["demos_ratio_2_to_1"] = ratio
        lines.append(f"\nratio 2 workers / 1 worker: {ratio:.2f}x")
        print(lines[-1])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(results, indent=1, default=str))
    out.with_suffix(".md").write_text(f"machine: {info}\n\n" + "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
