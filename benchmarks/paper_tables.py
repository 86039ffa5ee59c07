"""The paper's Tables II and III (Solana et al., MRS 2017, section VII), run through the harness.

A thin use of ``baselines.bench``: one sweep (each run in its own process, every path re-checked
by the harness's checker and scored by the same cost) into an SQLite database, then the tables.

Table II (``academic``): the raw T-RRT path, after 10 and 100 NEB sweeps (this project's NEB and
the paper's literal one, ``NEBParams.paper()``), and AT-RRT under the same wall-time budget:
average path cost (arc-length resampled), ratio to raw, path length ratio, time (planning for
the raw path and AT-RRT, the added smoothing time for NEB).

Table III (``academic``): GCM against standard shooting for two T-RRT presets, this project's
default (bidirectional, greedy connection) and the Move3D-like one (``move3d``: one tree,
direct downhill connection to the goal): success, time to a path, and both acceptance
measures (accepted extensions over extension attempts, the paper's "node acceptance"; valid
samples over samples drawn by the shooting function).

Run (about 15 minutes on 2 free cores with the defaults)::

    PYTHONPATH=. .venv/bin/python benchmarks/paper_tables.py --seeds 3 --time-limit 30 \\
        --db out/paper_tables.db

Rerunning with the same ``--db`` runs only what is missing. The machine (CPU, cores, load
average at start and end) is printed with the tables.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from baselines.bench.db import BenchDB
from baselines.bench.report import mean_ci
from baselines.bench.runner import sweep
from baselines.bench.suite import resolve_scenarios
from benchmarks.common import command_line, fmt, mean, median, write_json
from benchmarks.machine import machine_info

PAPER_TABLE_II = {"raw": (11.5, 93.0), "neb10": (9.25, 47.4), "neb100": (8.64, 473.8),
                  "atrrt": (7.58379, 50956.9)}  # fmt: skip
PAPER_TABLE_III = {"gcm": (93.0, 11.0), "standard": (2560.0, 0.4)}  # time s, acceptance %

TABLE_II = ["trrt+neb10", "trrt+neb100", "trrt+nebpaper10", "trrt+nebpaper100", "atrrt"]
TABLE_III = ["trrt+samples", "trrt-standard+samples", "move3d+samples", "move3d-standard+samples"]
#: ``--tables III-connect``: the same four with Move3D's connect extension (TRRTParams.extension)
TABLE_III_CONNECT = [
    "trrt-connect+samples",
    "trrt-connect-standard+samples",
    "move3d-connect+samples",
    "move3d-connect-standard+samples",
]


def _by_planner(runs: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in runs:
        out.setdefault(r["planner"], []).append(r)
    return out


def table_ii(runs: dict[str, list[dict]], budget: float) -> str:
    raw = {r["seed"]: r for r in runs.get("trrt+neb10", []) if r["solved"]}
    lines = [
        f"### Table II: academic, {len(runs.get('trrt+neb10', []))} seeds "
        f"({len(raw)} solved), {budget:g} s budget\n",
        "| method | average cost | ratio to raw | path length ratio | time (s), mean | "
        "time (s), median | paper cost | paper time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def row(label, costs, lengths, times, paper):
        ratio = mean(c / raw[s]["solution cost"] for s, c in costs.items() if s in raw)
        lrat = mean(x / raw[s]["solution length"] for s, x in lengths.items() if s in raw)
        pc, pt = PAPER_TABLE_II[paper]
        lines.append(
            f"| {label} | {fmt(mean(costs.values()))} | {fmt(ratio)} | {fmt(lrat)} | "
            f"{fmt(mean(times))} | {fmt(median(times))} | {pc} | {pt} |"
        )

    row(
        "raw T-RRT",
        {s: r["solution cost"] for s, r in raw.items()},
        {s: r["solution length"] for s, r in raw.items()},
        [r["time"] for r in raw.values()],
        "raw",
    )
    for spec, label, paper in (
        ("trrt+neb10", "+ NEB 10 (added time)", "neb10"),
        ("trrt+neb100", "+ NEB 100 (added time)", "neb100"),
        ("trrt+nebpaper10", "+ paper-literal NEB 10 (added time)", "neb10"),
        ("trrt+nebpaper100", "+ paper-literal NEB 100 (added time)", "neb100"),
    ):
        if spec not in runs:
            continue
        ok = [r for r in runs[spec] if r["simplified solution cost"] is not None]
        row(
            label,
            {r["seed"]: r["simplified solution cost"] for r in ok},
            {r["seed"]: r["simplified solution length"] for r in ok},
            [r["simplification time"] for r in ok],
            paper,
        )
    at = runs.get("atrrt", [])
    ok = [r for r in at if r["solved"]]
    if not at:
        return "\n".join(lines)
    row(
        f"AT-RRT ({budget:g} s budget; {len(ok)}/{len(at)} solved)",
        {r["seed"]: r["solution cost"] for r in ok},
        {r["seed"]: r["solution length"] for r in ok},
        [r["time"] for r in ok],
        "atrrt",
    )
    return "\n".join(lines)


def table_iii(runs: dict[str, list[dict]], budget: float) -> str:
    lines = [
        f"### Table III: GCM against standard shooting (academic, {budget:g} s budget)\n",
        "| T-RRT preset | sampler | success | time (s), mean ± 95 % CI of solved | median | "
        "accepted extensions / attempts | valid samples / samples | paper time (s) | "
        "paper acceptance |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for spec in TABLE_III + TABLE_III_CONNECT:
        rs = runs.get(spec, [])
        if not rs:
            continue
        ok = [r for r in rs if r["solved"]]
        m, h = mean_ci([r["time"] for r in ok])
        t = "-" if m is None else (f"{m:.2f}" if h is None else f"{m:.2f} ± {h:.2f}")
        acc = mean(r["acceptance rate"] for r in rs)
        vs = mean(r["valid sample rate"] for r in rs)
        sampler = "standard" if "-standard" in spec else "gcm"
        preset = "Move3D-like (mono, direct" if spec.startswith("move3d") else "ours (bi, greedy"
        preset += ", connect extension)" if "-connect" in spec else ")"
        pt, pa = PAPER_TABLE_III[sampler]
        lines.append(
            f"| {preset} | {sampler} | {len(ok)}/{len(rs)} | {t} | "
            f"{fmt(median(r['time'] for r in ok))} | "
            f"{fmt(None if acc is None else 100 * acc, 1)} % | "
            f"{fmt(None if vs is None else 100 * vs, 1)} % | {pt} | {pa} % |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0..S-1")
    ap.add_argument("--time-limit", "--budget", type=float, default=30.0, help="budget per run, s")
    ap.add_argument("--forest-seeds", type=int, default=0, help="seeds on forest (0: skip)")
    ap.add_argument("--forest-time-limit", type=float, default=120.0, help="forest budget, s")
    ap.add_argument("--out", type=Path, default=None, help="also write the runs here as JSON")
    ap.add_argument("--workers", type=int, default=None, help="runs at once (default: cores)")
    ap.add_argument(
        "--tables",
        default="II,III",
        help="which tables: II, III, III-connect (Table III with Move3D's connect extension)",
    )
    ap.add_argument("--db", type=Path, default=Path("out/paper_tables.db"))
    ap.add_argument("--quick", action="store_true", help="2 seeds, 10 s budgets")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.time_limit = min(args.seeds, 2), min(args.time_limit, 10.0)
    which = {t.strip() for t in args.tables.split(",")}
    planners = (TABLE_II if "II" in which else []) + (TABLE_III if "III" in which else [])
    planners += TABLE_III_CONNECT if "III-connect" in which else []
    before = machine_info()
    t0 = time.perf_counter()
    sweep(
        planners,
        resolve_scenarios("academic"),
        list(range(args.seeds)),
        str(args.db),
        time_limit=args.time_limit,
        workers=args.workers,
        name="paper",
    )
    if args.forest_seeds > 0:
        sweep(
            ["trrt+neb10", "trrt+neb100"],
            resolve_scenarios("forest"),
            list(range(args.forest_seeds)),
            str(args.db),
            time_limit=args.forest_time_limit,
            workers=args.workers,
            name="paper",
        )
    wall = time.perf_counter() - t0
    with BenchDB(args.db) as db:
        runs = _by_planner(db.runs("paper/academic"))
        forest = _by_planner(db.runs("paper/forest"))
    print(f"Command: `{command_line('paper_tables.py', argv)}`\n")
    print(f"Machine at start: {before}; load average at end {os.getloadavg()[0]:.2f}; "
          f"wall {wall:.0f} s\n")  # fmt: skip
    if "II" in which:
        print(table_ii(runs, args.time_limit) + "\n")
    if "III" in which or "III-connect" in which:
        print(table_iii(runs, args.time_limit))
    if forest:
        print("\n" + table_ii(forest, args.forest_time_limit).replace("Table II: academic",
                                                                      "Forest"))  # fmt: skip
    if args.out is not None:
        write_json(args.out, {"command": command_line("paper_tables.py", argv),
                              "machine": before, "academic": runs, "forest": forest})  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
