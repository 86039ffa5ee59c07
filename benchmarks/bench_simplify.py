"""Post-processing against the search (issue 18): NEB + shortcuts next to the planner's time.

For each seed of ``--scenario`` (default ``academic``), one :func:`run_pipeline` plans the raw
path (its ``plan`` time is the search's); then every recipe below simplifies that same raw path
with the generators the pipeline gives NEB and the shortcutter for that seed, and is timed:

* ``python``: :func:`~baselines.planning.simplify.simplify` with the pipeline's defaults (NEB 10,
  two rounds of 600 shortcut attempts each followed by NEB 10, a last pass that keeps the mean),
  every move in Python (``SimplifyConfig(compiled=False)``: the code before the compiled moves);
* ``today``: the same defaults with the compiled moves (:mod:`baselines.planning.compiled`,
  what ``gcm plan`` runs), whose path must be ``python``'s bit for bit (column ``same``);
* ``neb5``: the same with 5 NEB sweeps per stage;
* ``one-round``: the same with one shortcut round;
* ``shortcut-first``: 600 shortcut attempts on the raw path, NEB 10 on the shorter path, the last
  pass (one NEB instead of three).

Per recipe: the median over seeds of (post-processing time / search time) (target <= 1), the
same ratio on seed 0 (``gcm plan academic``'s run), the final path's average cost against
``python``'s (target: within 2 %), and every path valid.

    PYTHONPATH=. .venv/bin/python benchmarks/bench_simplify.py --seeds 0-9 --json out/simplify.json

The machine and its load average are printed at the start and the end.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.cli.seeds import parse_seeds
from baselines.planning.pipeline import PipelineConfig, _seed_sequence, run_pipeline
from baselines.planning.shortcut import ShortcutParams, Shortcutter
from baselines.planning.simplify import SimplifyConfig, simplify
from benchmarks.common import command_line, median, write_json
from benchmarks.machine import machine, machine_info


def _shortcut_first(problem, raw, neb_rng, cut_rng):
    """Shortcuts on the raw path, one NEB, the last mean-keeping pass."""
    from baselines.planning.neb import NEBSmoother

    cut = Shortcutter(problem.checker, problem.objective, ShortcutParams())
    path = cut.shortcut(raw, cut_rng).path
    path = NEBSmoother(problem.checker, problem.objective).smooth(path, 10, neb_rng).path
    keep = Shortcutter(problem.checker, problem.objective, ShortcutParams(keep_mean=True))
    return keep.shortcut(path, cut_rng).path


RECIPES = {
    "python": lambda pb, raw, a, b: simplify(pb, raw, SimplifyConfig(compiled=False), a, b).path,
    "today": lambda pb, raw, a, b: simplify(pb, raw, SimplifyConfig(), a, b).path,
    "neb5": lambda pb, raw, a, b: simplify(pb, raw, SimplifyConfig(neb_iters=5), a, b).path,
    "one-round": lambda pb, raw, a, b: (
        simplify(pb, raw, SimplifyConfig(shortcut_rounds=1), a, b).path
    ),
    "shortcut-first": _shortcut_first,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="academic")
    ap.add_argument("--seeds", type=parse_seeds, default=list(range(10)), help="A-B or a,b,c")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    print(machine_info())
    cfg = PipelineConfig(time_limit=60.0)
    problem = cfg.build_problem(args.scenario)
    run_pipeline(problem, cfg, seed=10_000)  # compile and warm up
    rows = []
    for seed in args.seeds:
        r = run_pipeline(problem, cfg, seed=seed)
        if not r.solved:
            print(f"seed {seed}: no path ({r.failure})")
            continue
        row = {"seed": seed, "search_s": r.stats["timings"]["plan"]}
        paths = {}
        for name, recipe in RECIPES.items():
            _, neb_rng, cut_rng = (np.random.default_rng(s) for s in _seed_sequence(seed).spawn(3))
            t0 = time.perf_counter()
            path = recipe(problem, r.raw, neb_rng, cut_rng)
            row[name] = {
                "post_s": time.perf_counter() - t0,
                "mean_cost": problem.objective.path_cost(path).mean,
                "valid": bool(problem.checker.check_path(path)[0]),
            }
            paths[name] = path
        for name in RECIPES:
            row[name]["same"] = bool(np.array_equal(paths[name], paths["python"]))
        rows.append(row)
        print(
            f"seed {seed}: search {row['search_s']:.2f} s; "
            + "; ".join(
                f"{k} {row[k]['post_s']:.2f} s, cost {row[k]['mean_cost']:.3f}" for k in RECIPES
            ),
            flush=True,
        )
    print(
        f"\n{'recipe':16s} {'post s (median)':>16s} {'post / search':>14s} {'seed 0':>7s} "
        f"{'cost / python':>14s} {'same':>5s} valid"
    )
    summary = {}
    for name in RECIPES:
        ratio = median([x[name]["post_s"] / x["search_s"] for x in rows])
        cost = float(np.mean([x[name]["mean_cost"] for x in rows]))
        ref = float(np.mean([x["python"]["mean_cost"] for x in rows]))
        valid = sum(x[name]["valid"] for x in rows)
        seed0 = [x[name]["post_s"] / x["search_s"] for x in rows if x["seed"] == 0]
        summary[name] = {
            "post_s_median": median([x[name]["post_s"] for x in rows]),
            "post_over_search_median": ratio,
            "post_over_search_seed0": seed0[0] if seed0 else None,
            "mean_cost_over_python": cost / ref,
            "same_path_as_python": sum(x[name]["same"] for x in rows),
            "valid": valid,
        }
        s = summary[name]
        s0 = "-" if not seed0 else f"{seed0[0]:.2f}"
        print(
            f"{name:16s} {s['post_s_median']:16.2f} {ratio:14.2f} {s0:>7s} {cost / ref:14.4f} "
            f"{s['same_path_as_python']:>5d} {valid}/{len(rows)}"
        )
    print(machine_info())
    if args.json:
        doc = {"command": command_line("bench_simplify.py", argv), "machine": machine()}
        write_json(args.json, {**doc, "rows": rows, "summary": summary})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
