"""``gcm demos``: record planner-expert demonstrations as a Minari dataset.

``gcm demos ENV_ID [--env-kwarg KEY=VALUE ...] --episodes N [--seed S] --dataset-id ID
[--root DIR] [--workers K] [--ray [ADDRESS]] [--keep-failures]`` (see
:func:`baselines.data.demos.make_demos`). Exit codes: 0 when the dataset is written, 2 on bad input,
3 when no episode could be kept, 130 when interrupted by Ctrl-C and 143 by SIGTERM (one line,
no traceback; the finished episodes are kept: the same command resumes). A second run on the
same root and id while one is writing it is refused (exit 2) before any work.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from typing import Any

from baselines.cli.evaluate import add_expert_option, parse_env_kwarg
from gcm_env.argtypes import int_in

__all__ = ["add_demos_command", "cmd_demos"]

EXIT_NONE_KEPT = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT; SIGTERM gives 128 + 15


_count = int_in(1, 10_000_000)
_seed = int_in(0, 2**63 - 1)


def add_demos_command(sub: Any) -> None:
    """Add ``demos`` to the ``gcm`` sub-command parsers."""
    p = sub.add_parser("demos", help="record planner-expert demonstrations (a Minari dataset)")
    p.add_argument("env_id", metavar="ENV_ID", help="a registered id, e.g. gcm_env/Academic-v0")
    p.add_argument(
        "--env-kwarg",
        type=parse_env_kwarg,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a keyword of gymnasium.make (repeatable), e.g. scenario=my.yaml",
    )
    p.add_argument("--episodes", type=_count, required=True, help="episodes to run")
    p.add_argument("--seed", type=_seed, default=0, help="episode k uses seed S + k (default 0)")
    p.add_argument("--dataset-id", required=True, metavar="ID", help="e.g. gcm/academic-expert-v0")
    p.add_argument(
        "--root",
        default=None,
        metavar="DIR",
        help="Minari root folder (default: MINARI_DATASETS_PATH or Minari's default)",
    )
    p.add_argument(
        "--workers", type=_count, default=None, help="worker processes (default: the core count)"
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the episodes on Ray (a local Ray without ADDRESS)",
    )
    p.add_argument(
        "--keep-failures",
        action="store_true",
        help="keep failed or violating episodes too (flagged in the metadata)",
    )
    p.add_argument(
        "--max-iterations",
        type=_count,
        default=None,
        help="planner iteration budget of each plan (default: the expert's)",
    )
    p.add_argument("--neb-iters", type=int, default=None, help="NEB sweeps (default: expert's)")
    add_expert_option(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_demos)


def cmd_demos(args: argparse.Namespace) -> int:
    from baselines.data.demos import interrupt_on_sigterm, signal_of

    with interrupt_on_sigterm():
        try:
            return _run(args)
        except KeyboardInterrupt as stop:  # before the episodes (checks, the shared reference)
            print("gcm demos: interrupted before the episodes started", file=sys.stderr)
            return 128 + signal_of(stop)


def _run(args: argparse.Namespace) -> int:
    from baselines.data.demos import _progress_printer, check_seeds, make_demos
    from baselines.policies.expert import ExpertConfig

    check_seeds(args.seed, args.episodes)  # before any work
    expert = ExpertConfig().with_overrides(dict(args.expert))
    changes = {}
    if args.max_iterations is not None:
        changes["max_iterations"] = args.max_iterations
    if args.neb_iters is not None:
        if args.neb_iters < 0:
            raise ValueError(f"--neb-iters must be >= 0, got {args.neb_iters}")
        changes["neb_iters"] = args.neb_iters
    if changes:
        expert = replace(expert, pipeline=replace(expert.pipeline, **changes))
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    on_episode, close = _progress_printer(args.episodes, sys.stderr.isatty() and not args.quiet)
    try:
        summary = make_demos(
            args.env_id,
            episodes=args.episodes,
            dataset_id=args.dataset_id,
            seed=args.seed,
            root=args.root,
            env_kwargs=dict(args.env_kwarg),
            expert=expert,
            workers=workers,
            ray=args.ray,
            keep_failures=args.keep_failures,
            on_episode=on_episode,
            on_note=lambda text: print(f"gcm demos: note: {text}", file=sys.stderr),
        )
    except RuntimeError as exc:
        print(f"gcm demos: {exc}", file=sys.stderr)
        return EXIT_NONE_KEPT
    finally:
        close()
    if summary.interrupted:
        import signal

        name = signal.Signals(summary.signal).name
        print(
            f"gcm demos: interrupted ({name}) after {summary.episodes} of {args.episodes} "
            "episodes; they are kept: run the same command to resume",
            file=sys.stderr,
        )
        return 128 + summary.signal
    ran = summary.episodes - summary.resumed
    rate = f", {ran / max(summary.wall_s, 1e-9) * 60:.1f} episodes/min" if ran else ""
    print(
        f"wrote {summary.path}: {summary.kept} of {summary.episodes} episodes kept "
        f"({summary.successes} successful and violation-free"
        + (f", {summary.resumed} resumed" if summary.resumed else "")
        + f"){rate}"
    )
    return 0
