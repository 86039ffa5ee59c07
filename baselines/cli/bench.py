"""``gcm bench`` and ``gcm bench-report`` (argument parsing only; the work is in the modules).

::

    gcm bench --planners trrt,move3d,ompl-trrt --scenarios quick --seeds 3 --time-limit 20 \\
        --db out/bench.db
    gcm bench --planners mypkg.planners:MyPlanner+neb --scenarios academic,my.yaml --db b.db
    gcm bench-report out/bench.db --peer ompl-trrt --out out/bench.md --plots out/bench/

Rerunning ``gcm bench`` with the same database runs only what is missing (an interrupted
sweep resumes). Exit code 0 when every run was recorded (whatever its outcome), 2 for bad
input.
"""

from __future__ import annotations

import argparse
import signal
import sys
from typing import Any

__all__ = ["add_bench_commands"]


from baselines.cli.seeds import parse_seeds
from gcm_env.argtypes import float_in, int_in

_positive_float = float_in(0.0, 1e7, open_lo=True)
_non_negative_float = float_in(0.0, 1e7)
_count = int_in(1, 10_000_000)


def _seeds(text: str) -> list[int]:
    """``S`` (seeds 0..S-1), ``A-B``, ``a,b,c`` or a mix (:mod:`baselines.cli.seeds`)."""
    return parse_seeds(text, bare_count=True)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def cmd_bench(args: argparse.Namespace) -> int:
    from baselines.bench.planner import parse_spec
    from baselines.bench.suite import resolve_scenarios

    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if not planners:
        raise ValueError(f"--planners {args.planners!r}: no planner")
    for p in planners:
        parse_spec(p)
    scenarios = resolve_scenarios(args.scenarios)
    log = None if not args.verbose else (lambda m: print(m, file=sys.stderr, flush=True))
    # SIGTERM (a scheduler, `kill`) stops the sweep as Ctrl-C does: the runs in flight killed
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = _sweep(args, planners, scenarios, log)
    except KeyboardInterrupt:
        print(
            f"interrupted: the runs that finished are in {args.db}; rerun the same command to "
            "resume",
            file=sys.stderr,
        )
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    status = ", ".join(f"{k} {v}" for k, v in sorted(summary.by_status.items())) or "nothing run"
    print(
        f"{args.db}: {summary.total} runs, {summary.skipped} already recorded, "
        f"{summary.ran} run now ({status})"
    )
    return 0


def _sweep(args: argparse.Namespace, planners, scenarios, log):
    from baselines.bench.runner import sweep

    return sweep(
        planners,
        scenarios,
        args.seeds,
        args.db,
        time_limit=args.time_limit,
        max_iterations=args.max_iterations,
        grace_s=args.grace,
        workers=args.workers,
        ray=args.ray,
        name=args.name,
        ompl_python=args.ompl_python,
        progress=not args.quiet,
        log=log,
    )


def cmd_bench_report(args: argparse.Namespace) -> int:
    from baselines.bench.report import report

    text = report(
        args.db, out=args.out, plot_dir=args.plots, peer=args.peer, experiment=args.experiment
    )
    if args.out is None:
        sys.stdout.write(text)
    return 0


def add_bench_commands(sub: Any) -> None:
    """Add ``bench`` and ``bench-report`` to the ``gcm`` sub-command parsers."""
    p = sub.add_parser("bench", help="run planners x scenarios x seeds into a results database")
    p.add_argument(
        "--planners",
        required=True,
        help="comma-separated specs: trrt, trrt-single, trrt-mono, move3d, trrt-connect, "
        "move3d-connect, atrrt (each also -standard), ompl-trrt, or module:Class; suffixes "
        "+neb[K], +shortcut, +samples",
    )
    p.add_argument(
        "--scenarios",
        default="quick",
        help="a suite (quick, full) or comma-separated scenario names or files (default quick)",
    )
    p.add_argument(
        "--seeds", type=_seeds, default=list(range(3)), help="S, A-B or a,b,c (default 3)"
    )
    p.add_argument(
        "--time-limit",
        type=_positive_float,
        default=20.0,
        metavar="SECONDS",
        help="planning budget of each run (default 20)",
    )
    p.add_argument("--max-iterations", type=_count, default=None, help="iteration budget")
    p.add_argument(
        "--grace",
        type=_non_negative_float,
        default=30.0,
        metavar="SECONDS",
        help="a run is killed time-limit + grace s after it started (default 30)",
    )
    p.add_argument("--db", required=True, metavar="FILE.db", help="SQLite results database")
    p.add_argument("--name", default="bench", help="sweep name (experiments are NAME/scenario)")
    p.add_argument("--workers", type=_count, default=None, help="runs at once (default: cores)")
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run on Ray (a local Ray without ADDRESS)",
    )
    p.add_argument("--ompl-python", default=None, help="OMPL interpreter (default .venv-ompl)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("-v", "--verbose", action="store_true", help="one line per finished run")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("bench-report", help="tables (Markdown) and plots (PNG) of a database")
    p.add_argument("db", metavar="FILE.db")
    p.add_argument("--out", default=None, metavar="FILE.md", help="write the tables here")
    p.add_argument("--plots", default=None, metavar="DIR", help="write the PNG plots here")
    p.add_argument("--peer", default=None, help="planner to give time ratios against")
    p.add_argument("--experiment", default=None, help="SQL LIKE pattern of experiment names")
    p.set_defaults(func=cmd_bench_report)
