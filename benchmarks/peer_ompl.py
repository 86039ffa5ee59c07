"""Peer run: OMPL's TRRT against this project's T-RRT on the same cost, validity and seeds.

A thin use of ``baselines.bench``: OMPL 1.7's ``og.TRRT`` runs behind the harness's planner
interface in its own interpreter (``baselines/bench/ompl_peer.py`` says how both planners see the
same problem and how to set up ``.venv-ompl``); every path, ours and OMPL's, is re-checked by the
harness's checker and scored by the same cost; times are planning alone (set-up excluded for
both). The tables are those of ``gcm bench-report --peer ompl-trrt``: success, time to first
solution, cost, and the ratio of each planner's median time to OMPL's per scenario.

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/peer_ompl.py --scenario academic --seeds 10 \\
        --time-limit 60 --with-mono --db out/peer_ompl.db

``--scenario`` also takes a suite name or a comma-separated list (``quick``, ``open,fleet-8``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from baselines.bench.db import BenchDB
from baselines.bench.ompl_peer import ompl_python
from baselines.bench.report import tables
from baselines.bench.runner import sweep
from baselines.bench.suite import resolve_scenarios
from benchmarks.common import command_line, write_json
from benchmarks.machine import machine_info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="OMPL TRRT against our T-RRT (same cost, validity)")
    ap.add_argument("--scenario", default="academic", help="scenario(s) or a suite name")
    ap.add_argument("--seeds", type=int, default=10, help="seeds 0..S-1")
    ap.add_argument("--time-limit", type=float, default=60.0, help="budget per run, s")
    ap.add_argument(
        "--validators",
        default="batched,discrete",
        help="OMPL motion validators: batched, discrete (comma separated; default both)",
    )
    ap.add_argument("--with-mono", action="store_true", help="also our mono-directional T-RRT")
    ap.add_argument("--ompl-python", type=Path, default=None, help="default .venv-ompl")
    ap.add_argument("--workers", type=int, default=None, help="runs at once (default: cores)")
    ap.add_argument("--db", type=Path, default=Path("out/peer_ompl.db"))
    ap.add_argument("--out", type=Path, default=None, help="also write the runs as JSON")
    args = ap.parse_args(argv)
    if ompl_python(args.ompl_python) is None:
        print(
            f"no OMPL interpreter at {args.ompl_python or '.venv-ompl'}; see "
            "baselines/bench/ompl_peer.py for the set-up",
            file=sys.stderr,
        )
        return 2
    peers = []
    for v in (v.strip() for v in args.validators.split(",") if v.strip()):
        if v not in ("batched", "discrete"):
            ap.error(f"unknown validator {v!r}")
        peers.append("ompl-trrt" if v == "batched" else "ompl-trrt-discrete")
    planners = ["trrt", *(["trrt-mono"] if args.with_mono else []), *peers]
    before = machine_info()
    t0 = time.perf_counter()
    sweep(
        planners,
        resolve_scenarios(args.scenario),
        list(range(args.seeds)),
        str(args.db),
        time_limit=args.time_limit,
        workers=args.workers,
        name="peer",
        ompl_python=None if args.ompl_python is None else str(args.ompl_python),
    )
    wall = time.perf_counter() - t0
    with BenchDB(args.db) as db:
        runs = [r for r in db.runs("peer/%") if r["planner"] in planners]
    cmd = command_line("peer_ompl.py", argv)
    print(f"Command: `{cmd}`\n")
    print(f"Machine at start: {before}; load average at end {os.getloadavg()[0]:.2f}; "
          f"wall {wall:.0f} s\n")  # fmt: skip
    print(f"### OMPL 1.7.0 TRRT vs ours, {args.seeds} seeds, {args.time_limit:g} s budget\n")
    print(tables(runs, peer=peers[0]))
    if args.out is not None:
        write_json(args.out, {"command": cmd, "machine": before, "runs": runs})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
