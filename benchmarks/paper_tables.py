"""Reproduce the paper's Tables II and III (Solana et al., MRS 2017, section VII) and a forest run.

Table II (``academic``, one row per method, averaged over seeds): the raw T-RRT path, the raw
path after 10 and 100 NEB iterations (this project's default NEB and the paper's literal one,
``NEBParams.paper()``), and AT-RRT under a stated wall-time budget: average path cost
(arc-length resampled, ``baselines.cost``) and computing time.

Table III (``academic``): GCM against standard shooting in T-RRT: time to a path, node
acceptance (accepted extensions over attempts) and success rate, the standard sampler under a
time budget.

Forest: raw T-RRT + NEB 10 / NEB 100 over a few seeds.

Run (the full set, about 30-40 minutes on a 2-core machine)::

    PYTHONPATH=. .venv/bin/python benchmarks/paper_tables.py --seeds 10 --budget 60 \\
        --out out/paper_tables.json

``--quick`` runs 3 seeds with small budgets (a smoke run of a few minutes). The tables are
printed as markdown with the machine (platform, CPU model, cores, load average); the JSON holds
every per-seed figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from baselines.neb import NEBParams, NEBSmoother
from baselines.pipeline import Problem, build_problem, plan_once
from benchmarks.common import command_line, fmt, mean, median, write_json
from benchmarks.machine import machine

PAPER_TABLE_II = {
    "raw": (11.5, 93.0),
    "neb10": (9.25, 47.4),
    "neb100": (8.64, 473.8),
    "atrrt": (7.58379, 50956.9),
}
PAPER_TABLE_III = {"gcm": (93.0, 0.11), "standard": (2560.0, 0.004)}


def smooth_runs(problem: Problem, path: np.ndarray, seed: int, params: NEBParams) -> dict:
    """NEB 10 and NEB 100 from one raw path (NEB 10 is the state after sweep 10 of the 100)."""
    snap: dict = {}
    t0 = time.perf_counter()

    def grab(it, res):
        if it == 10:
            snap["path"] = res.path.copy()
            snap["time"] = time.perf_counter() - t0

    res = NEBSmoother(problem.model, params).smooth(
        path, 100, np.random.default_rng(seed), callback=grab
    )
    out = {}
    for key, p, t in (("neb10", snap["path"], snap["time"]), ("neb100", res.path, res.time_s)):
        ok, seg = problem.checker.check_path(p)
        if not ok:
            raise RuntimeError(f"seed {seed}: NEB returned a path invalid at local path {seg}")
        out[key] = {
            "cost": problem.objective.path_cost(p).mean,
            "time": t,
            "length": problem.space.path_length(p),
            "n_waypoints": len(p),
        }
    return out


def _plan(problem: Problem, seed: int, **kwargs) -> tuple[np.ndarray | None, object, dict]:
    """``plan_once`` timed: the path, the stats and a record (solved, time s, acceptance, nodes)."""
    t0 = time.perf_counter()
    path, st = plan_once(problem, seed, **kwargs)
    record = {
        "solved": path is not None,
        "time": time.perf_counter() - t0,
        "acceptance": st.acceptance_rate,
        "nodes": st.nodes,
    }
    return path, st, record


def table_ii_iii(args, seeds: list[int]) -> dict:
    problem = build_problem("academic")
    rows = []
    for seed in seeds:
        row: dict = {"seed": seed}
        path, st, row["raw"] = _plan(problem, seed, time_limit=args.time_limit)
        row["raw"]["iterations"] = st.iterations
        if path is not None:
            row["raw"]["cost"] = problem.objective.path_cost(path).mean
            row["raw"]["length"] = problem.space.path_length(path)
            row["neb"] = smooth_runs(problem, path, seed, NEBParams())
            row["neb_paper"] = smooth_runs(problem, path, seed, NEBParams.paper())
        if args.budget > 0:
            t0 = time.perf_counter()
            apath, ast = plan_once(problem, seed, planner="atrrt", time_limit=args.budget)
            row["atrrt"] = {
                "solved": apath is not None,
                "time": time.perf_counter() - t0,
                "nodes": ast.nodes,
                "iterations": ast.iterations,
                "stop_reason": ast.stop_reason,
                "cost": problem.objective.path_cost(apath).mean if apath is not None else None,
                "length": problem.space.path_length(apath) if apath is not None else None,
            }
        if args.standard_budget > 0:
            _, sst, row["standard"] = _plan(
                problem, seed, sampler="standard", time_limit=args.standard_budget
            )
            row["standard"]["iterations"] = sst.iterations
        rows.append(row)
        _progress(row)
    return {"rows": rows}


def forest(args, seeds: list[int]) -> dict:
    problem = build_problem("forest")
    rows = []
    for seed in seeds:
        row: dict = {"seed": seed}
        path, _, row["raw"] = _plan(problem, seed, time_limit=args.forest_time_limit)
        if path is not None:
            row["raw"]["cost"] = problem.objective.path_cost(path).mean
            row["neb"] = smooth_runs(problem, path, seed, NEBParams())
        rows.append(row)
        _progress(row, "forest")
    return {"rows": rows}


def _progress(row: dict, tag: str = "academic") -> None:
    r = row["raw"]
    msg = f"[{tag} seed {row['seed']}] raw solved={r['solved']} t={r['time']:.1f}s"
    if r["solved"]:
        msg += f" cost={r['cost']:.2f}"
        n = row["neb"]
        msg += f" neb10={n['neb10']['cost']:.2f} ({n['neb10']['time']:.2f}s)"
        msg += f" neb100={n['neb100']['cost']:.2f} ({n['neb100']['time']:.2f}s)"
    for key in ("atrrt", "standard"):
        if key in row:
            a = row[key]
            msg += f" {key}: solved={a['solved']} t={a['time']:.1f}s"
            if a.get("cost") is not None:
                msg += f" cost={a['cost']:.2f}"
    print(msg, file=sys.stderr, flush=True)


def summarise(academic: dict, forest_res: dict | None, args) -> tuple[str, dict]:
    rows = academic["rows"]
    solved = [r for r in rows if r["raw"]["solved"]]
    raw_c = [r["raw"]["cost"] for r in solved]
    summ: dict = {"academic": {}, "forest": {}}
    lines = []
    lines.append(f"### Table II: academic, {len(rows)} seeds ({len(solved)} solved)\n")
    lines.append(
        "| method | average cost | ratio to raw | path length ratio | time (s), mean "
        "| time (s), median | paper cost | paper ratio | paper time (s) |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    raw_len = [r["raw"]["length"] for r in solved]

    def add(name, key, costs, times, paper_key, lengths=None):
        c, t = mean(costs), mean(times)
        ratio = mean([a / b for a, b in zip(costs, raw_c, strict=True)]) if costs else None
        lrat = mean([a / b for a, b in zip(lengths, raw_len, strict=True)]) if lengths else None
        pc, pt = PAPER_TABLE_II[paper_key]
        prat = pc / PAPER_TABLE_II["raw"][0]
        lines.append(
            f"| {name} | {fmt(c)} | {fmt(ratio)} | {fmt(lrat)} | {fmt(t)} | "
            f"{fmt(median(times))} | {pc} | {prat:.2f} | {pt} |"
        )
        summ["academic"][key] = {
            "cost": c,
            "ratio_to_raw": ratio,
            "length_ratio": lrat,
            "time_mean": t,
            "time_median": median(times),
        }

    add("raw T-RRT", "raw", raw_c, [r["raw"]["time"] for r in solved], "raw", raw_len)
    for tag, label in (("neb", "NEB"), ("neb_paper", "paper-literal NEB")):
        for it in ("neb10", "neb100"):
            add(
                f"+ {label} {it[3:]} (added time)",
                f"{tag}_{it}",
                [r[tag][it]["cost"] for r in solved],
                [r[tag][it]["time"] for r in solved],
                it,
                [r[tag][it]["length"] for r in solved],
            )
    at = [r["atrrt"] for r in solved if "atrrt" in r and r["atrrt"]["solved"]]
    if at and len(at) == len(solved):
        add(
            f"AT-RRT ({args.budget:g} s budget)",
            "atrrt",
            [a["cost"] for a in at],
            [a["time"] for a in at],
            "atrrt",
            [a["length"] for a in at],
        )
    elif any("atrrt" in r for r in rows):
        lines.append(
            f"| AT-RRT ({args.budget:g} s budget) | solved {len(at)}/{len(rows)} "
            "| - | - | - | - | 7.58 | 0.66 | 50956.9 |"
        )
    lines.append("")
    lines.append("### Table III: GCM against standard shooting (academic T-RRT)\n")
    lines.append(
        "| sampler | success | time (s), mean of solved | time (s), median | node "
        "acceptance | paper time (s) | paper acceptance |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for key, label, budget in (
        ("raw", "GCM", args.time_limit),
        ("standard", "standard", args.standard_budget),
    ):
        rs = [r[key] for r in rows if key in r]
        if not rs:
            continue
        ok = [x for x in rs if x["solved"]]
        acc = mean([x["acceptance"] for x in rs])
        pt, pa = PAPER_TABLE_III["gcm" if key == "raw" else "standard"]
        lines.append(
            f"| {label} ({budget:g} s budget) | {len(ok)}/{len(rs)} | "
            f"{fmt(mean([x['time'] for x in ok]))} | "
            f"{fmt(median([x['time'] for x in ok]))} | "
            f"{fmt(100 * acc if acc is not None else None)} % | {pt} | {100 * pa:.1f} % |"
        )
        summ["academic"][f"sampler_{label}"] = {
            "success": len(ok),
            "runs": len(rs),
            "acceptance": acc,
            "time_mean": mean([x["time"] for x in ok]),
            "time_median": median([x["time"] for x in ok]),
        }
    if forest_res is not None:
        frows = forest_res["rows"]
        fs = [r for r in frows if r["raw"]["solved"]]
        lines.append("")
        lines.append(
            f"### Forest: {len(frows)} seeds ({len(fs)} solved, "
            f"{args.forest_time_limit:g} s budget)\n"
        )
        lines.append("| method | average cost | ratio to raw | time (s), mean | time (s), median |")
        lines.append("|---|---|---|---|---|")
        fraw = [r["raw"]["cost"] for r in fs]
        for key, label, get in (
            ("raw", "raw T-RRT", lambda r: r["raw"]),
            ("neb10", "+ NEB 10 (added)", lambda r: r["neb"]["neb10"]),
            ("neb100", "+ NEB 100 (added)", lambda r: r["neb"]["neb100"]),
        ):
            cs = [get(r)["cost"] for r in fs]
            ts = [get(r)["time"] for r in fs]
            ratio = mean([a / b for a, b in zip(cs, fraw, strict=True)]) if cs else None
            lines.append(
                f"| {label} | {fmt(mean(cs))} | {fmt(ratio)} | {fmt(mean(ts))} | "
                f"{fmt(median(ts))} |"
            )
            summ["forest"][key] = {
                "cost": mean(cs),
                "ratio_to_raw": ratio,
                "time_mean": mean(ts),
                "time_median": median(ts),
            }
        summ["forest"]["success"] = f"{len(fs)}/{len(frows)}"
    return "\n".join(lines), summ


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..S-1 on academic")
    ap.add_argument(
        "--budget",
        type=float,
        default=60.0,
        help="AT-RRT wall-time budget per seed, s (0: skip AT-RRT)",
    )
    ap.add_argument("--time-limit", type=float, default=60.0, help="T-RRT budget per seed, s")
    ap.add_argument(
        "--standard-budget",
        type=float,
        default=60.0,
        help="standard-shooting T-RRT budget per seed, s (0: skip)",
    )
    ap.add_argument("--forest-seeds", type=int, default=3, help="seeds on forest (0: skip)")
    ap.add_argument("--forest-time-limit", type=float, default=300.0, help="forest budget, s")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="3 seeds, 10 s AT-RRT / standard budgets, 1 forest seed",
    )
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds = min(args.seeds, 3)
        args.budget = min(args.budget, 10.0)
        args.standard_budget = min(args.standard_budget, 10.0)
        args.forest_seeds = min(args.forest_seeds, 1)
    info = machine()
    t0 = time.perf_counter()
    academic = table_ii_iii(args, list(range(args.seeds)))
    forest_res = forest(args, list(range(args.forest_seeds))) if args.forest_seeds > 0 else None
    text, summ = summarise(academic, forest_res, args)
    info["loadavg_end"] = list(os.getloadavg())
    info["wall_s"] = time.perf_counter() - t0
    cmd = command_line("paper_tables.py", argv)
    print(f"Command: `{cmd}`\n")
    print(
        f"Machine: {info['platform']}, {info['cpu']}, {info['nproc']} cores, load average "
        f"{info['loadavg'][0]:.2f} at start, {info['loadavg_end'][0]:.2f} at end; "
        f"wall {info['wall_s']:.0f} s\n"
    )
    print(text)
    if args.out is not None:
        doc = {
            "machine": info,
            "args": vars(args) | {"out": str(args.out)},
            "command": cmd,
            "summary": summ,
            "academic": academic,
            "forest": forest_res,
        }
        write_json(args.out, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
