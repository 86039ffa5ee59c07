"""Planner time per iteration beside the model's batched evaluation, per fleet size.

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_fleet_sizes.py [--robots 4 8 ... 48 96]
[--iterations 600] [--batch 256] [--json out.json]``. For each fleet size a generated forest
(``generate_forest(seed, n_robots=N)``, density 0.06) is searched by T-RRT (the ``trrt`` planner,
planner seed 0) for exactly ``--iterations`` iterations, every connection it makes dropped so that
the search never ends early (:class:`UnsolvedTRRT`), and the compiled model
(``GCMModel.cost_and_validity``, the planner's hot call) evaluates ``--batch`` configurations of
the planner's own shooting function. Both are printed as times and as ratios to the smallest
fleet's row, in one run, with the machine and its load (issue 18: planning time per iteration
should grow no faster than the model's evaluation).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.planning.pipeline import build_problem, make_planner
from baselines.planning.trrt import TRRT
from benchmarks.common import command_line, fmt, write_json
from benchmarks.machine import machine, machine_info
from gcm_env.generate import generate_forest


def model_us_per_config(problem, batch: int, repeat: int, rng: np.random.Generator) -> float:
    """Best-of-``repeat`` microseconds per configuration of one batched model call, on
    configurations of the planner's shooting function."""
    qs = make_planner(problem, "trrt", formation=False).sampler.sample_batch(rng, batch)
    fn = problem.model.cost_and_validity
    fn(qs)  # compile / warm
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn(qs)
        best = min(best, time.perf_counter() - t)
    return best / batch * 1e6


class UnsolvedTRRT(TRRT):
    """T-RRT that drops every connection it makes, so a run lasts its whole iteration budget
    and times the work of an unsolved search (extensions and connection attempts) at any
    fleet size; a small forest is otherwise solved before its first iteration."""

    def _on_connected(self, s) -> None:
        s.connection = None


def planner_ms_per_iteration(problem, iterations: int, seed: int) -> float:
    """Milliseconds per iteration of ``iterations`` iterations of :class:`UnsolvedTRRT`."""
    p = make_planner(problem, "trrt")
    planner = UnsolvedTRRT(p.space, p.checker, p.objective, p.sampler, p.params)
    sc = problem.scenario
    res = planner.solve(sc.start, sc.goal, time_limit=None, max_iterations=iterations, rng=seed)
    return res.stats.elapsed / max(res.stats.iterations, 1) * 1e3


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 8, 12, 16, 24, 32, 48])
    ap.add_argument("--seed", type=int, default=1, help="forest seed (gcm generate --seed)")
    ap.add_argument("--iterations", type=int, default=600, help="planner iterations per size")
    ap.add_argument("--batch", type=int, default=256, help="configurations per model call")
    ap.add_argument("--repeat", type=int, default=5, help="model timing repeats (best kept)")
    ap.add_argument("--json", default=None, help="also write the rows here (atomically)")
    args = ap.parse_args(argv)
    if args.iterations < 1 or args.batch < 1 or args.repeat < 1:
        ap.error("--iterations, --batch and --repeat must be >= 1")
    if any(n < 2 for n in args.robots):
        ap.error(f"--robots: fleet sizes must be >= 2, got {args.robots}")
    print(machine_info())
    rng = np.random.default_rng(0)
    rows = []
    for n in sorted(args.robots):
        problem = build_problem(generate_forest(args.seed, n_robots=n))
        model_us = model_us_per_config(problem, args.batch, args.repeat, rng)
        ms = planner_ms_per_iteration(problem, args.iterations, 0)
        rows.append({"robots": n, "planner_ms_per_iteration": ms, "model_us_per_config": model_us})
        print(
            f"  {n} robots: planner {ms:.3f} ms/iteration, model {model_us:.2f} us/configuration",
            flush=True,
        )
    p0, m0 = rows[0]["planner_ms_per_iteration"], rows[0]["model_us_per_config"]
    print()
    print(
        f"| robots | planner ms / iteration | x {rows[0]['robots']}-robot row | "
        f"model us / configuration (batch {args.batch}) | x {rows[0]['robots']}-robot row | "
        "planner growth / model growth |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        gp, gm = r["planner_ms_per_iteration"] / p0, r["model_us_per_config"] / m0
        print(
            f"| {r['robots']} | {fmt(r['planner_ms_per_iteration'], 3)} | {fmt(gp)} | "
            f"{fmt(r['model_us_per_config'])} | {fmt(gm)} | {fmt(gp / gm)} |"
        )
    print()
    print(f"Command: `{command_line('bench_fleet_sizes.py', argv)}`; {machine_info()}")
    if args.json:
        write_json(args.json, {"machine": machine(), "args": vars(args), "rows": rows})


if __name__ == "__main__":
    main()
